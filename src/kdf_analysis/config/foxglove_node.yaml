# The parameters of the node kdf_foxglove (ros2 run kdf_analysis foxglove_node), with
# their defaults. Written by tools/node_config.py from the node's declarations:
# change those, then run it. Start the node with a copy holding your values:
#   ros2 run kdf_analysis foxglove_node --ros-args --params-file my_foxglove_node.yaml
kdf_foxglove:
  ros__parameters:
    # The ROS topics served (relative names resolve as any topic of the node, remaps included);
    #   read-only: set at start
    topics: ["/clock", "joint_states", "engine_state", "drivetrain_torques", "actuator_state", "actuator_command", "order_tracks", "/diagnostics"]
    # Address the WebSocket server listens on: 127.0.0.1 this machine only, 0.0.0.0 every network;
    #   read-only: set at start
    host: "127.0.0.1"
    # Port of the WebSocket server (Foxglove's default 8765; 0: any free port); range 0 .. 65535;
    #   read-only: set at start
    port: 8765
