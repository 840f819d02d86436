rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 3600000000000
  starting_time:
    nanoseconds_since_epoch: 1760000000000000000
  message_count: 108003
  topics_with_message_count:
    - topic_metadata:
        name: /ins/velocity
        type: geometry_msgs/msg/TwistStamped
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 5
            reliability: best_effort
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
      message_count: 36001
    - topic_metadata:
        name: /aid/velocity
        type: geometry_msgs/msg/TwistStamped
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 5
            reliability: best_effort
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
      message_count: 36001
    - topic_metadata:
        name: /sim/truth
        type: ins_health_msgs/msg/SimTruth
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_5943e066893dd78baa98751a8c5127ea1f6fe08798db2c31678fa09326c36a52
      message_count: 36001
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - matched_1h_0.mcap
  files:
    - path: matched_1h_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1760000000000000000
      duration:
        nanoseconds: 3600000000000
      message_count: 108003
  custom_data: ~
  ros_distro: jazzy
