# A strapdown INS that publishes its IMU and position beside its velocity: the coupled
# error model (the default) with its attitude and specific force from the IMU
# (sensor_msgs/msg/Imu with orientation) and its latitude from the INS position
# (sensor_msgs/msg/NavSatFix). The topic names are those of `ins-health simulate
# --scenario strapdown` and bags/strapdown_20min; put your INS's names here. Every
# other parameter keeps its default (see config/ins_health.yaml); give the unit's
# datasheet values (gyro drift, turn-on bias, accelerometer) where you know them.
/**:
  ros__parameters:
    imu_topic: /ins/imu              # sensor_msgs/msg/Imu: attitude and specific force
    position_topic: /ins/fix         # sensor_msgs/msg/NavSatFix: latitude and height
