# metadata.yaml as rosbag2 on Jazzy (0.26.x) writes it, one topic, one file. Built by hand from
# rosbag2's jazzy branch, not recorded: YAML::convert<BagMetadata>::encode,
# convert<TopicInformation / TopicMetadata / FileInformation>::encode
# (rosbag2_storage/include/rosbag2_storage/yaml.hpp) give the fields and their order,
# convert<rclcpp::QoS>::encode with version 9 (rosbag2_storage/src/rosbag2_storage/qos.cpp)
# the QoS list with rmw's policy strings (rmw_qos_*_policy_to_str). The values are those of a
# `ros2 bag record /tf_static` of robot_state_publisher; the hash is the one
# `ros2 topic info -v /tf` prints on Jazzy for tf2_msgs/msg/TFMessage.
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 0
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 1
  topics_with_message_count:
    - topic_metadata:
        name: /tf_static
        type: tf2_msgs/msg/TFMessage
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 1
            reliability: reliable
            durability: transient_local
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
        type_description_hash: RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087
      message_count: 1
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - rosbag2_2023_11_14-22_13_20_0.mcap
  files:
    - path: rosbag2_2023_11_14-22_13_20_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1700000000000000000
      duration:
        nanoseconds: 0
      message_count: 1
  custom_data: ~
  ros_distro: jazzy
