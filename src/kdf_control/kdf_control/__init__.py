"""kdf_control: parameter synthesis, lookup tables, and the controller node that
schedules eccentricity and phase from speed and load.

Pure (no rclpy): ``scheduling``, ``supervision``. ROS: ``nodes``."""
