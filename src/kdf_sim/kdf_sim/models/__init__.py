"""Component models: engine excitation and cylinder pressure, the built-in engines, the
double-crank mechanism and its designs, the ideal transfer function, actuators and the
operating profile (pure Python)."""
