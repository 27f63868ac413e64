"""kdf_analysis: order tracking (live and offline), bags, the rig fit, plots, and the ``kdf``
command line that starts the graph.

Pure (no rclpy): ``orders``, ``bags``, ``rig``, ``plots``. ROS: ``nodes``, ``graph`` (the
nodes in one process, the main job), ``bench``, and ``app`` (the command line; its
commands import ROS only when they run)."""
