# kdf project: a 1.0 l turbocharged petrol three-cylinder with its KDF.
# Checked by `kdf project check FILE`; the schema: `kdf project schema`. SI units, except
# where a name says otherwise (_deg: degrees, _rpm: rpm).
format: kdf project 1
name: i3_1l0_turbo
description: >-
  3-cylinder turbocharged petrol engine of 1.0 l, the size of the current small
  three-cylinders (about 170 N m from 1400 to 4500 rpm). Rod length and oscillating mass
  are typical values for an engine of that size, not data of a particular engine.
engine:
  firing_order: [1, 2, 3]
  bore: 0.0719
  stroke: 0.082
  rod_length: 0.137
  compression_ratio: 10.0
  oscillating_mass: 0.45
  pressure:
    model: single_zone
    wiebe: {start_deg: -12, duration_deg: 50}
    polytropic: 1.32
    idle_intake: 0.45e5
    boost: 1.0e5
    boost_speed_rpm: 1800
    full_load:
      speed_rpm: [600, 1000, 1400, 4500, 5500, 6000]
      torque: [100.0, 130.0, 170.0, 170.0, 160.0, 150.0]
crankshaft: {model: rigid, inertia: 0.04}
device:
  fitted: kdf
# Mechanism: planet ratio 1.5 (the main order), 60 mm carrier. Flywheel inertia and
# eccentricity travel put full compensation at full load near 1700 rpm, as in the paper's
# Fig. 6, with moving masses of a compact design.
kdf:
  geometry: {r_cg: 0.036, r_pg: 0.024, crank_radius: 0.070, rod_length: 0.080}
  masses: {flywheel: 0.08, planet_mass: 0.5, planet_inertia: 1.5e-4, pin_mass: 0.05,
           rod_mass: 0.15, rod_inertia: 1.0e-4, rod_centre: 0.5,
           counterweight_inertia: 2.0e-3}
  eccentricity_max: 0.003
# The paper's test rig carries this mechanism with its travel to 6 mm (validated at 4 mm).
rig:
  eccentricity_max: 0.006
