# The seed paper's experiment: its one-channel error model and mismatched a-priori
# gyro-drift model.
#
# S. M. Gladkin's experiment gives the Kalman filter of the Schuler loop (one channel
# per horizontal axis, the paper's eqs. 4-10) a mismatched a-priori model of the gyro
# drift, sigma_m = 0.01 deg/h and tau_m = 360 s, while the true drift is
# sigma = 1 deg/h, tau = 3600 s (the simulator's default truth). The interval
# identification must then find the true model inside the box and raise the
# model-mismatch flag. Every other parameter keeps its default
# (see config/ins_health.yaml). For a strapdown INS use the default error model
# (coupled) instead.
/**:
  ros__parameters:
    error_model: paper               # the paper's one Schuler loop per channel
    sigma_w_nominal_deg_h: 0.01      # nominal gyro drift std dev sigma_m, deg/h
    tau_w_nominal: 360.0             # nominal gyro drift correlation time tau_m, s
