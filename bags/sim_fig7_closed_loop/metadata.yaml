rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 10000000000
  files:
  - duration:
      nanoseconds: 10000000000
    message_count: 8208
    path: closed_loop.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 8208
  relative_file_paths:
  - closed_loop.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 2001
    topic_metadata:
      name: /hasel/measurement
      offered_qos_profiles: []
      serialization_format: cdr
      type: hasel_interfaces/msg/RigMeasurement
      type_description_hash: 
        RIHS01_63da2ead42fdb4c53423e00dda0827b75ad9f0ed973464ad7f785e2d7b21c5be
  - message_count: 1002
    topic_metadata:
      name: /hasel/voltage_command
      offered_qos_profiles: []
      serialization_format: cdr
      type: hasel_interfaces/msg/VoltageCommand
      type_description_hash: 
        RIHS01_ca7a3e7480e0614eb31c50ea710630a8b2f43cb36172547381e0dbd8ea2de13a
  - message_count: 2001
    topic_metadata:
      name: /hasel/state_estimate
      offered_qos_profiles: []
      serialization_format: cdr
      type: hasel_interfaces/msg/StateEstimate
      type_description_hash: 
        RIHS01_8bfb70e699d1de95ac38d7f4439bd9b12dc2d7ea835cea9f952ebeb747f600cd
  - message_count: 2001
    topic_metadata:
      name: /hasel/sim/ground_truth
      offered_qos_profiles: []
      serialization_format: cdr
      type: hasel_interfaces/msg/StateEstimate
      type_description_hash: 
        RIHS01_8bfb70e699d1de95ac38d7f4439bd9b12dc2d7ea835cea9f952ebeb747f600cd
  - message_count: 1002
    topic_metadata:
      name: /hasel/controller/status
      offered_qos_profiles: []
      serialization_format: cdr
      type: hasel_interfaces/msg/ControllerStatus
      type_description_hash: 
        RIHS01_97e808121bfa30884f8f139dd1f9d37721fefb792c45679a0f605f6f21c3852c
  - message_count: 197
    topic_metadata:
      name: /hasel/output/status
      offered_qos_profiles: []
      serialization_format: cdr
      type: hasel_interfaces/msg/OutputStatus
      type_description_hash: 
        RIHS01_298da8fa002fb63ed3b6bd0cf0e32f86cf7b1be895759ecd63f14976cb0717ce
  - message_count: 4
    topic_metadata:
      name: /hasel/sim/disturbance
      offered_qos_profiles: []
      serialization_format: cdr
      type: hasel_interfaces/msg/Disturbance
      type_description_hash: 
        RIHS01_e7070d47e480384fec2ec131e8df49b504a91c1db8de66e7a718b99a6992058e
  version: 9
