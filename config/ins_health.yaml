# ins_health parameters: every parameter, each set to its default.
#
# Load with:  ros2 run ins_health ins_health --ros-args --params-file config/ins_health.yaml
# (or `ins-health replay --params-file ...`). Units are SI unless the key carries a unit
# suffix: `_deg_h` (deg/h, for sigma_w_*), `_mg` (milli-g, for accel_sigma), `_mrad`
# (milliradian, for initial_tilt_sigma). Give each parameter in one form only.
# The nominal model (1 deg/h, 3600 s) is the simulator's default truth; see
# config/paper_mismatch.yaml for the paper's mismatched a-priori model.
/**:
  ros__parameters:
    # --- Schuler-loop error model --------------------------------------------------
    gravity: 9.80665                 # gravity g in the Schuler loop, m/s^2
    earth_radius: 6371000.0          # Earth radius R in the Schuler loop, m
    accel_sigma_mg: 0.1              # accelerometer error std dev sigma_a, mg (SI key: accel_sigma, m/s^2)
    accel_tau: 1200.0                # accelerometer error correlation time tau_a, s
    tau_w_nominal: 3600.0            # nominal (a-priori) gyro drift correlation time tau_m, s
    sigma_w_nominal_deg_h: 1.0       # nominal (a-priori) gyro drift std dev sigma_m, deg/h (SI key: sigma_w_nominal, rad/s)
    initial_velocity_sigma: 0.3      # initial velocity error std dev, m/s
    initial_tilt_sigma_mrad: 0.3     # initial tilt (vertical deflection) std dev, mrad (SI key: initial_tilt_sigma, rad)
    aid_velocity_sigma: 0.1          # aid velocity noise std dev when the message has no valid covariance, m/s

    # --- identification box (log-spaced grid of drift models) -----------------------
    tau_w_min: 60.0                  # lower edge of the box for tau_w, s
    tau_w_max: 36000.0               # upper edge of the box for tau_w, s (> tau_w_min)
    sigma_w_min_deg_h: 0.001         # lower edge of the box for sigma_w, deg/h (SI key: sigma_w_min, rad/s)
    sigma_w_max_deg_h: 10.0          # upper edge of the box for sigma_w, deg/h (SI key: sigma_w_max, rad/s)
    tau_w_cells: 13                  # number of log-spaced tau_w cells, count (3..=200)
    sigma_w_cells: 17                # number of log-spaced sigma_w cells, count (3..=200)
    forgetting_time: 3600.0          # time constant of the forgetting log-likelihood weighting the mixture, s
    identify_period: 10.0            # period of the identification (peak interpolation, interval), s
    interval_chi2: 5.99              # chi-square threshold of the identified interval, - (2 dof; 5.99 is 95%)
    glr_threshold: 30.0              # GLR threshold of the model-mismatch flag 2 (max L_c - L_nominal), - (monitored continuously: 30 keeps an 8 h flight with a correct model below ~1e-3 false alarms)

    # --- block-NIS consistency test -------------------------------------------------
    nis_block_length: 10.0           # length of one NIS block, s
    nis_blocks: 6                    # blocks summed in the block-NIS statistic (its chi-square dof), count
    nis_raise_threshold: 27.86       # block-NIS raise threshold, - (chi2_6 at 1 - 1e-4)
    nis_clear_threshold: 5.35        # block-NIS clear threshold, - (< nis_raise_threshold)
    nis_raise_count: 2               # consecutive blocks above the raise threshold to raise the flag, count
    nis_clear_count: 3               # consecutive blocks below the clear threshold to clear the flag, count
    edge_persistence: 600.0          # time the best cell must sit on the box boundary before the edge flag, s

    # --- input handling -------------------------------------------------------------
    aid_timeout: 2.0                 # no aid update for longer than this (message time) makes a channel STALE, s
    innovation_gate: 6.0             # |nu| / sqrt(S) beyond this rejects the aid sample, -
    time_jump_reset: 1.0             # a stamp going back by more than this resets the estimator (smaller: rejected), s
    ins_buffer: 2.0                  # length of INS history kept for interpolation, s
    ins_max_gap: 0.5                 # largest INS sample interval interpolated across, s (<= ins_buffer)
    max_pending_aid: 64              # largest number of aid samples waiting for INS coverage, count (1..=100000)
    gain_freeze_tolerance: 1.0e-8    # relative gain/innovation-variance change under which a cell freezes its gain, -
    weight_floor: 1.0e-12            # mixture weights below this are dropped, - (0 < weight_floor < 1)

    # --- topics, message types, frames, diagnostics -----------------------------------
    ins_topic: "ins/velocity"        # INS velocity topic, ROS name
    aid_topic: "aid/velocity"        # aid velocity topic, ROS name
    ins_type: "geometry_msgs/msg/TwistStamped"  # INS message type: geometry_msgs/msg/TwistStamped,
                                     #   geometry_msgs/msg/TwistWithCovarianceStamped,
                                     #   geometry_msgs/msg/Vector3Stamped or nav_msgs/msg/Odometry
    aid_type: "geometry_msgs/msg/TwistStamped"  # aid message type (same choices as ins_type)
    ins_frame: "enu"                 # frame of the INS velocity vectors: enu or ned
    aid_frame: "enu"                 # frame of the aid velocity vectors: enu or ned
    hardware_id: "ins"               # hardware_id written into every diagnostic status, string
    diagnostics_period: 1.0          # period of /diagnostics in message time (also sent at every level change), s
    use_sim_time: false              # ROS standard: take time from /clock, bool
