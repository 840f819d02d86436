# The seed paper's error model with a correct a-priori gyro-drift model.
#
# The one-channel Schuler-loop model (the paper's eqs. 4-10) with the nominal model at
# its default, 1 deg/h and 3600 s: the simulator's default truth, so that a flight of
# the paper's scenario (`simulate --scenario matched`, bags/matched_1h) never flags.
# Every other parameter keeps its default (see config/ins_health.yaml).
/**:
  ros__parameters:
    error_model: paper               # the paper's one Schuler loop per channel
