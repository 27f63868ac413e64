"""Shaping of the actuator command: saturation to the actuator's travel, a dead band on the
target (a change smaller than the band keeps the target taken before: no dithering), rate
limits on eccentricity and phase (the phase along the shorter way on its circle), and the
fall-back ramp to e = 0 that the watchdog asks for when the operating point goes stale.

The phase command is continuous: phases a period ``2 pi / i`` apart are the same mechanism,
but the actuator turns the centre gear through every angle between them, so the command
steps by a period only where it would leave the actuator's travel (``PHASE_TRAVEL``)."""
import math

from kdf_sim.common.units import wrap_phase
from kdf_sim.common.validation import in_range, positive

PHASE_TRAVEL = math.pi  # rad: the phase actuator's end stops, -pi .. pi (as the sim's)


class CommandShaper:
    """``update(dt, e, phase)`` moves the command towards a target; ``fall_back(dt)`` ramps
    it to e = 0 at ``fallback_rate`` with the phase held. Units: m, rad, s."""

    def __init__(self, eccentricity_max: float, eccentricity_rate: float, phase_rate: float,
                 dead_band_eccentricity: float = 0.0, dead_band_phase: float = 0.0,
                 fallback_rate: float | None = None, phase_period: float = 2 * math.pi):
        self.eccentricity_max = positive('limits.eccentricity_max', eccentricity_max, 'm')
        self.eccentricity_rate = positive('limits.eccentricity_rate', eccentricity_rate, 'm/s')
        self.phase_rate = positive('limits.phase_rate', phase_rate, 'rad/s')
        self.dead_band_eccentricity = in_range('dead_band.eccentricity', dead_band_eccentricity,
                                               0.0, 1.0, 'm')
        self.dead_band_phase = in_range('dead_band.phase', dead_band_phase, 0.0, math.pi, 'rad')
        self.fallback_rate = positive('watchdog.fallback_rate', fallback_rate or eccentricity_rate,
                                      'm/s')
        self.phase_period = positive('phase_period', phase_period, 'rad')
        self.eccentricity = 0.0
        self.phase = 0.0
        self.target = (0.0, 0.0)  # the target last taken; smaller changes stay in the dead band
        self.saturated = False

    def update(self, dt: float, eccentricity: float, phase: float) -> tuple[float, float]:
        """The command after ``dt`` seconds towards the target (``eccentricity``, ``phase``)."""
        e = min(max(eccentricity, 0.0), self.eccentricity_max)
        self.saturated = e != eccentricity
        held_e, held_phase = self.target
        if abs(e - held_e) > self.dead_band_eccentricity or e == 0.0:
            held_e = e
        if abs(wrap_phase(phase - held_phase, self.phase_period)) > self.dead_band_phase:
            held_phase = phase
        self.target = (held_e, held_phase)
        self.eccentricity += _limit(held_e - self.eccentricity, self.eccentricity_rate * dt)
        turn = wrap_phase(held_phase - self.phase, self.phase_period)
        self.phase = self._in_travel(self.phase + _limit(turn, self.phase_rate * dt))
        return self.eccentricity, self.phase

    def _in_travel(self, phase: float) -> float:
        """``phase`` moved by whole periods into the actuator's travel where it is outside
        (a period longer than the travel: wrapped about 0)."""
        period = self.phase_period
        if period > 2 * PHASE_TRAVEL:
            return wrap_phase(phase, period)
        while phase > PHASE_TRAVEL:
            phase -= period
        while phase < -PHASE_TRAVEL:
            phase += period
        return phase

    def take_over(self, eccentricity: float, phase: float) -> None:
        """Starts from where the actuators stand (a controller restarted under a running
        mechanism), not from e = 0: no step in the compensation."""
        self.eccentricity = min(max(eccentricity, 0.0), self.eccentricity_max)
        self.phase = self._in_travel(phase)
        self.target = (self.eccentricity, self.phase)

    def fall_back(self, dt: float) -> tuple[float, float]:
        """The command after ``dt`` seconds of the fall-back ramp to e = 0."""
        self.eccentricity -= min(self.eccentricity, self.fallback_rate * dt)
        return self.eccentricity, self.phase


def _limit(value, bound):
    return max(-bound, min(bound, value))
