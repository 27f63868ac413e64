# Torques and forces inside the drivetrain (or the rig) at one sample, published by
# the simulation on `drivetrain_torques`. A quantity the running model does not
# have is NaN. SI units (REP-103).

std_msgs/Header header        # stamp: sim time of the sample

float64 engine_torque         # N m, engine torque on the crankshaft
float64 compensation_torque   # N m, torque of the mechanism (KDF) on the crankshaft, positive in the direction of rotation
float64 clutch_torque         # N m, torque transmitted into the gearbox input (clutch damper or DMF secondary)
float64 load_torque           # N m, torque the load (road load or dynamometer) takes off the driveline
float64 rod_force             # N, connecting-rod force of the mechanism, tension positive
float64 torque_sensor_torque  # N m, torque in the rig's torque sensor, positive when it drives the mechanism
