# True state and drift model of one horizontal channel (simulation only). SI units.

# Channel name: "east" or "north".
string axis
# True error state: [dV (m/s), delta (rad), da (m/s^2), dw (rad/s)].
float64[4] state
# True gyro-drift correlation time (s).
float64 tau_w
# True gyro-drift standard deviation (rad/s).
float64 sigma_w
