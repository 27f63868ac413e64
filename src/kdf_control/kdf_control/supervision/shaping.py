"""Shaping of the actuator command: saturation to the actuator's travel, a dead band on the
target (a change smaller than the band keeps the target taken before: no dithering), rate
limits on eccentricity and phase (the phase along the shorter way on its circle), and the
fall-back ramp to e = 0 that the watchdog asks for when the operating point goes stale."""
import math

from kdf_sim.common.units import wrap_phase
from kdf_sim.common.validation import in_range, positive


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
        self.phase = wrap_phase(self.phase + _limit(turn, self.phase_rate * dt), self.phase_period)
        return self.eccentricity, self.phase

    def take_over(self, eccentricity: float, phase: float) -> None:
        """Starts from where the actuators stand (a controller restarted under a running
        mechanism), not from e = 0: no step in the compensation."""
        self.eccentricity = min(max(eccentricity, 0.0), self.eccentricity_max)
        self.phase = wrap_phase(phase, self.phase_period)
        self.target = (self.eccentricity, self.phase)

    def fall_back(self, dt: float) -> tuple[float, float]:
        """The command after ``dt`` seconds of the fall-back ramp to e = 0."""
        self.eccentricity -= min(self.eccentricity, self.fallback_rate * dt)
        return self.eccentricity, self.phase


def _limit(value, bound):
    return max(-bound, min(bound, value))
