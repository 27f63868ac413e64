"""The controller's decisions as plain classes: mode and watchdog supervision, command
shaping (saturation, dead band, rate limits), the adaptive trim (pure Python)."""
