"""rosbag2 recordings: reading signals (JointState by joint, any message by path, in bulk),
test campaigns of bags, and recovering a recording that was never closed (pure Python, with
rosbags)."""
