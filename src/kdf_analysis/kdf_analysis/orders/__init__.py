"""Order tracking in the angle domain and its accuracy cases (pure Python)."""
