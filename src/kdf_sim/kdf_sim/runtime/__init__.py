"""The sim node's decisions as plain classes on numbers and timestamps: its parameters and the
simulation they configure, pacing, the operating-point rate, the check of actuator commands,
the loop-latency ring, the start gate (pure Python)."""
