"""kdf_control: parameter synthesis, lookup tables, and the controller node that
schedules eccentricity and phase from speed and load.

The modules other than ``control_node`` are pure Python (no rclpy)."""
