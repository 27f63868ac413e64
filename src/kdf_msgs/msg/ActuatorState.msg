# State of the two actuators of the mechanism as the simulation (or the rig) moves
# them, published on `actuator_state`. SI units (REP-103).

std_msgs/Header header        # stamp: sim time of the sample

uint8 STATUS_TRACKING = 0      # settled on the command
uint8 STATUS_RATE_LIMITED = 1  # moving towards the command at a rate limit
uint8 STATUS_AT_LIMIT = 2      # the command lies beyond the travel: held at the end of travel
uint8 STATUS_REJECTED = 3      # the last command was invalid (NaN, out of range) and was ignored
uint8 status

float64 eccentricity           # m, actual eccentricity e
float64 phase                  # rad, actual phase beta
float64 eccentricity_rate      # m/s, rate of change of e
float64 phase_rate             # rad/s, rate of change of beta
float64 eccentricity_command   # m, command being followed
float64 phase_command          # rad, command being followed
