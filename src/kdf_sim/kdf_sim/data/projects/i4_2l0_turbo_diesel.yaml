# kdf project: a 2.0 l turbocharged four-cylinder diesel with its KDF.
# Checked by `kdf project check FILE`; the schema: `kdf project schema`. SI units, except
# where a name says otherwise (_deg: degrees, _rpm: rpm).
format: kdf project 1
name: i4_2l0_turbo_diesel
description: >-
  4-cylinder turbocharged diesel of 2.0 l (340 N m from 1750 to 3000 rpm). The
  oscillating mass is a typical value for an engine of that size, not data of a particular
  engine.
engine:
  firing_order: [1, 3, 4, 2]
  bore: 0.081
  stroke: 0.0955
  rod_length: 0.144
  compression_ratio: 16.2
  oscillating_mass: 1.0
  pressure:
    model: single_zone
    wiebe: {start_deg: -6, duration_deg: 60}
    polytropic: 1.34
    idle_intake: 1.0e5
    boost: 1.5e5
    boost_speed_rpm: 1750
    full_load:
      speed_rpm: [600, 1000, 1500, 1750, 3000, 3500, 4500]
      torque: [120.0, 200.0, 300.0, 340.0, 340.0, 300.0, 220.0]
crankshaft: {model: rigid, inertia: 0.04}
device:
  fitted: kdf
# Mechanism: planet ratio 2 (the main order).
kdf:
  geometry: {r_cg: 0.040, r_pg: 0.020, crank_radius: 0.070, rod_length: 0.080}
  masses: {flywheel: 0.10, planet_mass: 0.45, planet_inertia: 1.0e-4, pin_mass: 0.05,
           rod_mass: 0.15, rod_inertia: 1.0e-4, rod_centre: 0.5,
           counterweight_inertia: 2.0e-3}
  eccentricity_max: 0.003
