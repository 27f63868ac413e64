"""The live view (pure Python: no rclpy): ROS 2 message schemas as Foxglove and MCAP take
them, and a Foxglove WebSocket server with a channel per ROS topic. The ROS node that feeds it
is ``kdf_analysis.nodes.foxglove_node``."""
