# kdf project: the six-cylinder diesel of Mendes, Meirelles and Zampieri (2008), on its
# measured pressure trace and peak pressure over speed, with its crankshaft as 9 inertias
# from the pulley to the flywheel (data of the openTorsion project, MIT licence: the files
# and their LICENSE in ../opentorsion_ice/). SI units, except where a name says otherwise.
format: kdf project 1
name: mendes2008_6cyl
description: >-
  Six-cylinder diesel of Mendes et al. (2008): measured pressure trace, peak pressure over
  speed, 9-inertia crankshaft with a rigid flywheel on a dynamometer.
engine:
  firing_order: [1, 5, 3, 6, 2, 4]
  bore: 0.105
  stroke: 0.137
  rod_length: 0.207
  compression_ratio: 17.0
  oscillating_mass: 2.521
  pressure:
    model: measured
    trace: {file: ../opentorsion_ice/pressure_data.csv, angle_unit: deg, pressure_unit: MPa,
            firing_tdc: 360}
    peak_pressure: {file: ../opentorsion_ice/peak_data.csv, pressure_unit: MPa}
crankshaft:
  model: lumped
  names: [pulley, gear, cyl1, cyl2, cyl3, cyl4, cyl5, cyl6, flywheel]
  inertia: [0.0170, 0.0090, 0.0467, 0.0327, 0.0467, 0.0467, 0.0327, 0.0487, 2.0750]
  stiffness: [1.106e6, 1.631e6, 1.253e6, 1.253e6, 1.678e6, 1.253e6, 1.253e6, 1.976e6]
  throws: [cyl1, cyl2, cyl3, cyl4, cyl5, cyl6]
  node_damping: [0.0, 0.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 0.0]
  shaft_damping: {model: loss_factor, value: 0.035}
  inertias_include_masses: true
device:
  fitted: none
