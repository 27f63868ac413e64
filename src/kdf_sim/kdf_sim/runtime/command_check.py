"""The check of the actuator commands the sim receives, and the actuators' status it leads to:
an invalid command is rejected and the last valid one holds."""
import enum
import math

from kdf_sim.models.actuator import Actuator

TOLERANCE = 1e-9  # rounding a controller's arithmetic may add at the ends of the ranges


class ActuatorStatus(enum.Enum):
    """What the actuators do (``kdf_msgs/ActuatorState.status``)."""

    TRACKING = enum.auto()  # settled on the command
    RATE_LIMITED = enum.auto()  # moving towards the command at a rate limit
    AT_LIMIT = enum.auto()  # the command lies beyond the travel: held at the end of travel
    REJECTED = enum.auto()  # the last command was invalid and was ignored


def command_problem(eccentricity: float, phase: float, eccentricity_max: float) -> str | None:
    """Why a command of ``eccentricity`` (m) and ``phase`` (rad) is invalid, or None: both
    must be finite, the eccentricity in [0, eccentricity_max] m, the phase in [-pi, pi]."""
    e, b = eccentricity, phase
    if not (math.isfinite(e) and math.isfinite(b)):
        return (f'actuator_command rejected: eccentricity {e!r} m and phase {b!r} rad '
                'must be finite')
    if not -TOLERANCE <= e <= eccentricity_max + TOLERANCE:
        return (f'actuator_command rejected: eccentricity {e:g} m outside '
                f'[0, {eccentricity_max:g}] m')
    if not -math.pi - TOLERANCE <= b <= math.pi + TOLERANCE:
        return f'actuator_command rejected: phase {b:g} rad outside [-pi, pi]'
    return None


class CommandCheck:
    """Passes valid commands to the ``eccentricity`` and ``phase`` actuators and keeps what
    the last command did: rejected (its reason kept), or held at the end of travel."""

    def __init__(self, eccentricity: Actuator, phase: Actuator):
        self.eccentricity, self.phase = eccentricity, phase
        self.rejected_commands = 0
        self.last_rejection = ''
        self.rejected = False  # the last command
        self.saturated = False  # the last valid command lies beyond the travel

    def receive(self, eccentricity: float, phase: float) -> str | None:
        """Takes a command (m, rad); returns why it was rejected, None if it was taken."""
        problem = command_problem(eccentricity, phase, self.eccentricity.high)
        if problem:
            self.rejected_commands += 1
            self.rejected = True
            self.last_rejection = problem
            return problem
        self.rejected = False
        eccentricity_held = self.eccentricity.set_command(eccentricity)
        phase_held = self.phase.set_command(phase)
        self.saturated = eccentricity_held or phase_held
        return None

    def status(self) -> ActuatorStatus:
        """The actuators' status now: a rejection first, then the end of travel, then a rate
        limit."""
        if self.rejected:
            return ActuatorStatus.REJECTED
        if self.saturated:
            return ActuatorStatus.AT_LIMIT
        if self.eccentricity.rate_limited or self.phase.rate_limited:
            return ActuatorStatus.RATE_LIMITED
        return ActuatorStatus.TRACKING
