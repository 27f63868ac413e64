"""ROS plumbing every kdf node shares: stamps and diagnostics, parameters, the main loop."""
