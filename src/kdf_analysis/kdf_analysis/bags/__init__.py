"""rosbag2 recordings: reading signals, and recovering a recording that was never closed
(pure Python, with rosbags)."""
