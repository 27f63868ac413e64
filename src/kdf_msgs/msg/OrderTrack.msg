# Amplitude and phase of chosen orders of one signal over one window that is uniform
# in shaft angle, published by the analysis node on `order_tracks`. The component of
# order k is amplitudes[i] * cos(orders[i] * angle + phases[i]), angle = shaft angle
# in rad counted from the start of the four-stroke cycle. SI units (REP-103).

std_msgs/Header header             # stamp: sim time the estimate is valid for (centre of the window)

string signal                      # the tracked signal, e.g. "joint_states/crankshaft/velocity"
string unit                        # unit of amplitudes and overall_level, e.g. "rad/s", "N m"
float64 speed                      # rad/s, mean shaft speed over the window
float64 window_angle               # rad, window length in shaft angle
float64 window_duration            # s, window length in time
float64 overall_level              # signal unit, RMS of the signal's fluctuating part over the window

float64[] orders                   # 1, orders per shaft revolution (1.5 = one and a half per revolution)
float64[] amplitudes               # signal unit, amplitude of each order
float64[] phases                   # rad, phase of each order, (-pi, pi]
float64[] amplitude_uncertainties  # signal unit, one standard deviation of each amplitude
float64[] phase_uncertainties      # rad, one standard deviation of each phase
