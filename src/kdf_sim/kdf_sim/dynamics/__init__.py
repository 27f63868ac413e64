"""Drivetrain dynamics: the lumped torsional models (SMF, DMF, DMF with pendulums, KDF,
crankshaft chain), their compiled integrator, steady states, linear modes, the stepped
simulation the sim node runs, and the Fig. 6 sweep over speed (pure Python)."""
