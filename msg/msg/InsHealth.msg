# Health of an inertial navigation system, estimated by ins-health.

uint8 OK=0
uint8 WARN=1
uint8 ERROR=2
uint8 STALE=3

# stamp: time of the latest INS sample used; frame_id: navigation frame (ENU).
std_msgs/Header header

# Overall level: the worst of the channels' levels (OK, WARN, ERROR, STALE).
uint8 level
# Human-readable summary of the reason for the level.
string message

# One entry per horizontal channel, "east" then "north".
ChannelHealth[] channels

# Counts of accepted and rejected input samples.
InputCounters inputs
