# Health estimate of one horizontal channel of the Schuler-loop error model.
# All quantities are SI.

# Channel name: "east" or "north".
string axis

# Filter state: [dV (m/s), delta (rad), da (m/s^2), dw (rad/s)].
float64[4] state
# State covariance, 4x4 row-major, in the units of the state products.
float64[16] covariance

# Gyro-drift correlation time: estimate and interval bounds (s).
float64 tau_w
float64 tau_w_lo
float64 tau_w_hi
# Gyro-drift standard deviation: estimate and interval bounds (rad/s).
float64 sigma_w
float64 sigma_w_lo
float64 sigma_w_hi
# Nominal (configured) drift model: correlation time (s) and standard deviation (rad/s).
float64 tau_w_nominal
float64 sigma_w_nominal
# Estimate minus nominal: correlation time (s) and standard deviation (rad/s).
float64 d_tau_w
float64 d_sigma_w
# Drift driving-noise intensity q = 2 sigma^2 / tau: estimate and bounds (rad^2/s^3).
float64 q_w
float64 q_w_lo
float64 q_w_hi

# Generalised likelihood ratio statistic of model mismatch and its threshold (dimensionless).
float64 glr
float64 glr_threshold
# Block normalised innovation squared and its threshold (dimensionless).
float64 nis_block
float64 nis_threshold
# Latest velocity innovation and its predicted standard deviation (m/s).
float64 innovation
float64 innovation_sigma

# The drift model does not fit the data (GLR above threshold).
bool model_mismatch
# The innovations are inconsistent with their predicted covariance (NIS above threshold).
bool output_inconsistent
# An identified parameter lies at the edge of its search interval.
bool param_at_edge
# No recent input on this channel.
bool stale

# Channel level: one of InsHealth's OK, WARN, ERROR, STALE.
uint8 level
# Human-readable reason for the level.
string message
