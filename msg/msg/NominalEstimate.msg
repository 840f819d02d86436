# Estimates of the plain nominal filter (the paper's M1-M4 with the configured nominal
# gyro-drift model, no identification), run by `replay --with-nominal` on the same
# observations and variances as the estimator, for comparison.

# stamp: the aid sample's stamp; frame_id: navigation frame (ENU).
std_msgs/Header header
# One entry per horizontal channel, "east" then "north".
NominalChannel[] channels
