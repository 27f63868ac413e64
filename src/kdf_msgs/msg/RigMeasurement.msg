# One sample of the test rig's measurements (paper section 5). SI units; the header stamp is
# the time of the sample (sim time for the rig model).
std_msgs/Header header

float64 torque_sensor_torque  # N m: torque between stand flywheel and mechanism (safety clutch and sensor)
float64 rod_force             # N: axial force in the connecting rod, tension positive
float64 carrier_angle         # rad: planet carrier angle, unwrapped
float64 carrier_speed         # rad/s: planet carrier speed
float64 stand_acceleration    # rad/s^2: angular acceleration of the stand flywheel
float64 stand_speed           # rad/s: stand flywheel speed
float64 speed_setpoint        # rad/s: set-point of the motor's speed controller
float64 motor_torque          # N m: torque of the drive motor
float64 eccentricity          # m: eccentricity set on the mechanism
float64 phase                 # rad: center gear angle beta
