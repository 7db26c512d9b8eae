rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    c4il.command: c4il record --env HalfCheetah-v5 --policy 
      runs/cheetah_100k/policy.zip --episodes 3 --out bags/half_cheetah_runner 
      --seed 0 --storage mcap
    c4il.deterministic: 'true'
    c4il.dt: '0.05'
    c4il.env_id: HalfCheetah-v5
    c4il.episodes: '[{"index": 1, "first": 0, "length": 1001, "seed": 0, "return":
      3588.9144489377877, "terminated": false, "truncated": true}, {"index": 2, "first":
      1001, "length": 1001, "seed": 1, "return": 3631.3842677731454, "terminated":
      false, "truncated": true}, {"index": 3, "first": 2002, "length": 1001, "seed":
      2, "return": 3621.75152811771, "terminated": false, "truncated": true}]'
    c4il.format: c4il-demonstration-1
    c4il.joint_names: '["rootx", "rootz", "rooty", "bthigh", "bshin", "bfoot", "fthigh",
      "fshin", "ffoot"]'
    c4il.policy: runs/cheetah_100k/policy.zip
    c4il.policy_sha256: 
      3ae5cb229fb0270dcdb623df66916be1cb11c7dc946510656f1ae2edb7a32c92
    c4il.recorder: c4il record
    c4il.seed: '0'
    c4il.topic: /expert/joint_states
  duration:
    nanoseconds: 150100000000
  files:
  - duration:
      nanoseconds: 150100000000
    message_count: 3003
    path: half_cheetah_runner.mcap
    starting_time:
      nanoseconds_since_epoch: 1797761337648941819
  message_count: 3003
  relative_file_paths:
  - half_cheetah_runner.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1797761337648941819
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 3003
    topic_metadata:
      name: /expert/joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
