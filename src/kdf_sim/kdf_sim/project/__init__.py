"""Project files: one YAML file describes a user's powertrain (engine, crankshaft, flywheel
devices, KDF mechanism, driveline and load, test rig, lookup table, design bounds)."""
