# The parameters of the node kdf_replay (ros2 run kdf_analysis replay_node), with
# their defaults. Written by tools/node_config.py from the node's declarations:
# change those, then run it. Start the node with a copy holding your values:
#   ros2 run kdf_analysis replay_node --ros-args --params-file my_replay_node.yaml
kdf_replay:
  ros__parameters:
    # The rosbag2 to replay; read-only: set at start
    bag: ""
    # Bag seconds per wall second; 0: as fast as possible; range 0 .. 1000; read-only: set at start
    rate: 1.0
    # Start again at the end (time jumps back); read-only: set at start
    loop: false
    # Topics to replay (empty: all); read-only: set at start
    topics: [""]
    # Show progress on stderr; read-only: set at start
    progress: true
    # /clock messages per second of bag time (at most one per message); range 1 .. 1e+06; read-
    #   only: set at start
    clock_rate: 1000.0
    # Start once every replayed topic has this many subscribers; range 0 .. 100; read-only: set at
    #   start
    wait_subscribers: 0
