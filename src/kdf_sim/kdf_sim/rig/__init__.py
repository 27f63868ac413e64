"""The test rig of the paper's Fig. 8: drive and stand flywheel under speed control, the
elastic coupling and the mechanism with backlash (pure Python)."""
