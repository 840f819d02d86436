# Ground truth of a simulation run, for evaluating ins-health.

# stamp: simulated time of the truth sample; frame_id: navigation frame (ENU).
std_msgs/Header header
# One entry per horizontal channel, "east" then "north".
ChannelTruth[] channels
