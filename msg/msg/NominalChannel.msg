# One horizontal channel of the plain nominal filter. All quantities are SI.

# Channel name: "east" or "north".
string axis
# Filter state: [dV (m/s), delta (rad), da (m/s^2), dw (rad/s)].
float64[4] state
# State covariance, 4x4 row-major, in the units of the state products.
float64[16] covariance
# Velocity innovation and its predicted standard deviation (m/s).
float64 innovation
float64 innovation_sigma
# The gyro-drift model of the filter: correlation time (s) and standard deviation (rad/s).
float64 tau_w
float64 sigma_w
