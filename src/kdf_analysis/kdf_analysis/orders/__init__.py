"""Order tracking in the angle domain (the tracker, the angle from a speed signal), the joint
signals it reads, and its accuracy cases (pure Python)."""
