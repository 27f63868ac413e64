# State of the engine (on the rig: of the drive) at one sample, published by the
# simulation on `engine_state`. The controller schedules eccentricity and phase on
# speed and load. SI units (REP-103).

std_msgs/Header header   # stamp: sim time of the sample

float64 crank_angle      # rad, crank angle within the four-stroke cycle, [0, 4 pi); 0 = top dead centre of cylinder 1 at the start of its power stroke
float64 speed            # rad/s, crankshaft angular speed
float64 load             # 1, engine load as a fraction of full load, [0, 1]
float64 engine_torque    # N m, instantaneous engine torque on the crankshaft (gas + oscillating masses, all cylinders)
float64 mean_torque      # N m, mean engine torque over the cycle at this speed and load
