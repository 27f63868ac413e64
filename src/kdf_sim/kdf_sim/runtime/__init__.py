"""The sim node's decisions as plain classes on numbers and timestamps: pacing, the check of
actuator commands, the loop-latency ring, the start gate (pure Python)."""
