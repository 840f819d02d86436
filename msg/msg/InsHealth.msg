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
