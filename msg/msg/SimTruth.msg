# Ground truth of a simulation run, for evaluating ins-health.

# stamp: simulated time of the truth sample; frame_id: navigation frame (ENU).
std_msgs/Header header
# One entry per horizontal channel, "east" then "north".
ChannelTruth[] channels

# Strapdown simulation only (empty otherwise): the true errors in the order of
# InsHealth.coupled_state, and the true aid latency (s).
float64[] coupled_state
float64 aid_latency
