# The parameters of the node kdf_analysis (ros2 run kdf_analysis analysis_node), with
# their defaults. Written by tools/node_config.py from the node's declarations:
# change those, then run it. Start the node with a copy holding your values:
#   ros2 run kdf_analysis analysis_node --ros-args --params-file my_analysis_node.yaml
kdf_analysis:
  ros__parameters:
    # Samples from joint_states (sensor_msgs/JointState, a message a sample) or sample_blocks
    #   (kdf_msgs/SampleBlock: many samples a message); read-only: set at start
    input: "joint_states"
    # Joint of joint_states whose signal is tracked; read-only: set at start
    joint: "crankshaft"
    # Tracked field: position, velocity or effort; read-only: set at start
    field: "velocity"
    # Joint whose position is the shaft angle (empty: the tracked joint); read-only: set at start
    angle_joint: ""
    # Integrate the angle joint's velocity for the shaft angle (no position; phases refer to the
    #   first sample); read-only: set at start
    angle_from_speed: false
    # Tracked orders (1); read-only: set at start
    orders: [1.5, 3.0]
    # Window length in shaft angle (rad); 4 pi = one four-stroke cycle; range 0.1 .. 1000; read-
    #   only: set at start
    window_angle: 12.566370614359172
    # Shaft angle between window starts (rad), at most window_angle; range 0.1 .. 1000; read-only:
    #   set at start
    hop_angle: 6.283185307179586
    # Windows slower than this are not published, only reported (rpm); range 0 .. 20000
    min_speed_rpm: 300.0
