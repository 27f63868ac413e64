# Command to the two actuators of the mechanism, published by the controller on
# `actuator_command`: the eccentricity e of the crank pin and the phase beta (angle
# of the center gears). SI units (REP-103).

std_msgs/Header header               # stamp: sim time at which the command was computed
builtin_interfaces/Time input_stamp  # stamp of the engine_state sample this command answers (end-to-end latency)

uint8 MODE_OFF = 0        # eccentricity commanded to 0: the mechanism is a plain flywheel
uint8 MODE_FIXED = 1      # eccentricity and phase from the controller's parameters
uint8 MODE_LOOKUP = 2     # eccentricity and phase from the lookup table over speed and load
uint8 MODE_FALLBACK = 3   # operating-point input stale or invalid: ramping to e = 0
uint8 mode

float64 eccentricity         # m, commanded eccentricity after shaping, [0, e_max]
float64 phase                # rad, commanded phase beta after shaping, (-pi, pi]
float64 eccentricity_target  # m, eccentricity before rate limiting (table or fixed value plus trim)
float64 phase_target         # rad, phase before rate limiting
float64 eccentricity_trim    # m, adaptive correction contained in eccentricity_target (0 when off)
float64 phase_trim           # rad, adaptive correction contained in phase_target (0 when off)
