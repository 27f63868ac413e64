"""kdf_sim: models of the kinematically driven flywheel, its drivetrain and test rig,
and the simulation node that is the time authority of the kdf graph.

The modules other than ``sim_node`` are pure Python (no rclpy)."""
