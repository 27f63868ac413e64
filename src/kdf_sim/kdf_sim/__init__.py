"""kdf_sim: models of the kinematically driven flywheel, its drivetrain and test rig,
and the simulation node that is the time authority of the kdf graph.

Pure (no rclpy): ``common``, ``models``, ``dynamics``, ``rig``, ``runtime``. ROS: ``ros`` (the
plumbing every node shares) and ``nodes``."""
