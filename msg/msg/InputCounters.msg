# Counts of input samples since start (monotonic, never reset except on node restart).

# INS velocity input.
InputCount ins
# Aiding (reference) velocity input.
InputCount aid
# Number of filter resets.
uint64 resets
# Number of detected gaps in the INS input.
uint64 gaps
# INS attitude and specific-force input (sensor_msgs/Imu; coupled error model).
InputCount imu
# INS position input (sensor_msgs/NavSatFix; coupled error model).
InputCount position
