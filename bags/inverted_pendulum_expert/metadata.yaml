rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    c4il.command: c4il record --env InvertedPendulum-v5 --policy 
      bags/inverted_pendulum_expert.zip --episodes 5 --out 
      bags/inverted_pendulum_expert --seed 0 --storage mcap
    c4il.deterministic: 'true'
    c4il.dt: '0.04'
    c4il.env_id: InvertedPendulum-v5
    c4il.episodes: '[{"index": 1, "first": 0, "length": 1001, "seed": 0, "return":
      1000.0, "terminated": false, "truncated": true}, {"index": 2, "first": 1001,
      "length": 1001, "seed": 1, "return": 1000.0, "terminated": false, "truncated":
      true}, {"index": 3, "first": 2002, "length": 1001, "seed": 2, "return": 1000.0,
      "terminated": false, "truncated": true}, {"index": 4, "first": 3003, "length":
      1001, "seed": 3, "return": 1000.0, "terminated": false, "truncated": true},
      {"index": 5, "first": 4004, "length": 1001, "seed": 4, "return": 1000.0, "terminated":
      false, "truncated": true}]'
    c4il.format: c4il-demonstration-1
    c4il.joint_names: '["slider", "hinge"]'
    c4il.policy: bags/inverted_pendulum_expert.zip
    c4il.policy_sha256: 
      37207b2f64469043765e5c575a0e023a7058b115610c7258dba2336002c03bea
    c4il.recorder: c4il record
    c4il.seed: '0'
    c4il.topic: /expert/joint_states
  duration:
    nanoseconds: 200160000000
  files:
  - duration:
      nanoseconds: 200160000000
    message_count: 5005
    path: inverted_pendulum_expert.mcap
    starting_time:
      nanoseconds_since_epoch: 1797100722627793839
  message_count: 5005
  relative_file_paths:
  - inverted_pendulum_expert.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797100722627793839
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 5005
    topic_metadata:
      name: /expert/joint_states
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
