# Health of an inertial navigation system, estimated by ins-health.

uint8 OK=0
uint8 WARN=1
uint8 ERROR=2
uint8 STALE=3

# stamp: time of the latest INS sample used; frame_id: navigation frame (ENU).
std_msgs/Header header

# Overall level: the channels' levels combined as diagnostic_aggregator does (the worst;
# STALE counts as ERROR unless every channel is STALE).
uint8 level
# Human-readable summary of the reason for the level.
string message

# One entry per horizontal channel, "east" then "north".
ChannelHealth[] channels

# Counts of accepted and rejected input samples.
InputCounters inputs

# Error model of the estimate: "paper" (one Schuler loop per channel, the paper's
# eqs. 4-10) or "coupled" (the navigation-frame error model of a strapdown INS).
string error_model

# The coupled model's own outputs (zero, false or empty with the paper's model). SI.
# Azimuth (heading) error phi_U and its standard deviation (rad).
float64 azimuth_error
float64 azimuth_error_sigma
# Aid latency (s): compensated (the parameter aid_latency), identified, and the 95 %
# interval of the identified value.
float64 aid_latency_compensated
float64 aid_latency
float64 aid_latency_lo
float64 aid_latency_hi
# The attitude came from the INS's IMU (else from the track, the flight path and the
# bank of a coordinated turn); the latitude and height from the INS (else the site
# parameters).
bool attitude_from_imu
bool position_from_ins
# The coupled model's state and standard deviations, in this order:
# [0-1] dV_E, dV_N (m/s); [2-4] phi_E, phi_N, phi_U (rad); [5] latitude error (rad);
# [6-8] accelerometer errors x, y, z (m/s^2, body); [9-11] gyro drifts x, y, z
# (rad/s, body; the Gauss-Markov part); [12] aid latency error (s); [13-15] gyro
# turn-on biases x, y, z (rad/s, body; absent in bags of versions before them).
# Later versions append, so an index keeps its meaning.
float64[] coupled_state
float64[] coupled_sigma

# Health tests, one entry per channel as in channels. The thresholds not given as
# parameters are derived from the false-alarm budget (per channel and flight hour).
float64 false_alarms_per_hour
# GLR since start (cumulative log-likelihoods); channels[].glr is the windowed one the
# model-mismatch flag uses.
float64[] glr_since_start
# Edge statistic (one-sided score test at the box's edge, normalised to chi-square(1))
# and its threshold.
float64[] edge_statistic
float64 edge_threshold
# The drift is smaller than the box's smallest sigma_w: information, level OK.
bool[] drift_below_box

# The unit (parameter ledger_path; empty arrays without a ledger), one entry per channel
# as in channels: its gyro-drift model from its other flights in the ledger and this
# flight so far, combined as `ins-health ledger show` combines them (M6 on the sum of
# the flights' log-likelihood surfaces, the half-life ledger_half_life), refreshed once
# a diagnostics_period. SI.
# Flights combined besides this one, and the aid hours of all of them with this one (h).
uint32[] unit_flights
float64[] unit_hours
# Correlation time (s), standard deviation (rad/s) and q = 2 sigma^2 / tau (rad^2/s^3),
# each with its 95 % interval.
float64[] unit_tau_w
float64[] unit_tau_w_lo
float64[] unit_tau_w_hi
float64[] unit_sigma_w
float64[] unit_sigma_w_lo
float64[] unit_sigma_w_hi
float64[] unit_q_w
float64[] unit_q_w_lo
float64[] unit_q_w_hi
# Trend test of this flight against the unit's other flights: the likelihood ratio
# 2 [max L_flight + max L_others - max (L_flight + L_others)], chi-square(2) while the
# drift model stays the same, and its threshold at false_alarms_per_hour for this
# flight's aid hours so far; drift_model_changed when above (information: the level is
# the in-flight tests'). The ledger's verdict is the test of the whole flight.
float64[] trend_statistic
float64[] trend_threshold
bool[] drift_model_changed
