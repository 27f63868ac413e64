"""The signal order tracking takes from ``sensor_msgs/JointState`` samples, live or out of a
bag: the value of one joint's field and the shaft angle from another joint's position (or its
velocity), the unwrapping of a position that wraps, and the checks of a live sample."""
import enum
import math
from collections.abc import Sequence
from typing import NamedTuple, Protocol

from kdf_analysis.orders.tracker import MAX_ANGLE, SpeedAngle
from kdf_sim.common.units import REVOLUTION

UNITS = {'position': 'rad', 'velocity': 'rad/s', 'effort': 'N m'}  # of the JointState fields
FIELDS = tuple(UNITS)


class JointStates(Protocol):
    """A JointState message as rclpy or rosbags gives it."""

    name: Sequence[str]
    position: Sequence[float]
    velocity: Sequence[float]
    effort: Sequence[float]


class JointPick:
    """Picks the ``field`` (one of FIELDS) of ``joint`` and the angle of ``angle_joint``
    (default: ``joint``): its position, or with ``angle_from_speed`` its velocity (to be
    integrated)."""

    def __init__(self, joint: str, field: str, angle_joint: str = '',
                 angle_from_speed: bool = False):
        self.joint, self.field = joint, field
        self.angle_joint = angle_joint or joint
        self.angle_field = 'velocity' if angle_from_speed else 'position'

    def pick(self, msg: JointStates) -> tuple[float, float] | None:
        """(value, angle) of a sample, None if it lacks either (a joint not named, an array
        shorter than the names)."""
        try:
            value = getattr(msg, self.field)[msg.name.index(self.joint)]
            angle = getattr(msg, self.angle_field)[msg.name.index(self.angle_joint)]
        except (ValueError, IndexError):
            return None
        return value, angle


class Unwrap:
    """A shaft position that wraps (at 2 pi or 4 pi) unwrapped sample by sample: a step back
    by more than pi is a wrap, undone by whole turns. A shaft turns forward, so steps forward
    are kept as they are, however large (a sparse unwrapped record)."""

    def __init__(self):
        self.last = None  # the last position as received (rad)
        self.offset = 0.0  # the whole turns added to it (rad)

    def unwrap(self, angle: float) -> float:
        """The unwrapped angle (rad) of the next sample's position ``angle`` (rad). An angle
        that is not finite gives NaN and changes nothing; one beyond +-MAX_ANGLE, or whose
        unwrapped value would leave it (turns added without end by a position that keeps
        stepping back), starts again from the position as it is."""
        if not math.isfinite(angle):
            return math.nan
        if not -MAX_ANGLE <= angle <= MAX_ANGLE:
            return self.restart(angle)
        offset = self.offset
        if self.last is not None and angle < self.last - math.pi:
            offset += REVOLUTION * round((self.last - angle) / REVOLUTION)
        unwrapped = float(angle) + offset
        if not -MAX_ANGLE <= unwrapped <= MAX_ANGLE:
            return self.restart(angle)
        self.last, self.offset = angle, offset
        return unwrapped

    def restart(self, angle: float) -> float:
        """Starts again at the position ``angle`` (rad): a time that jumped back (a bag that
        loops), not a wrap; returns it."""
        self.last = angle
        self.offset = 0.0
        return float(angle)


class Outcome(enum.Enum):
    """What became of a live sample (``JointSamples.take``)."""

    TRACKED = 'tracked'  # a sample for the tracker
    RESTARTED = 'restarted'  # the same, after a time going back: the tracking starts again
    MISSING = 'missing'  # the joint or its field is not in the message: skipped
    INVALID = 'invalid'  # a value or angle out of range, or a stamp not normalised: skipped


class Sample(NamedTuple):
    """A sample for the order tracker: time (s), unwrapped shaft angle (rad), value."""

    time: float
    angle: float
    value: float


NANOSECONDS = 1_000_000_000
INVALID_SAMPLE = (f'a NaN or infinite value, an angle or speed beyond +-{MAX_ANGLE:g}, or a stamp '
                  'with nanosec >= 1e9')


class JointSamples:
    """The samples of live order tracking, one JointState message at a time: the value and
    angle picked by ``pick`` (with ``angle_from_speed`` the angle joint's velocity, integrated
    over the stamps), checked, the angle unwrapped; a time going back restarts the unwrapping
    and the integral. A value must be finite, the angle (or speed) within +-MAX_ANGLE (as the
    tracker takes them), the stamp normalised (nanosec below 1e9); an integrated angle that
    would leave +-MAX_ANGLE (a stamp far ahead) starts the integral again there."""

    def __init__(self, pick: JointPick, angle_from_speed: bool = False):
        self.pick = pick
        self.angle_from_speed = angle_from_speed
        self.speed_angle = SpeedAngle()
        self.unwrap = Unwrap()
        self.last_ns = None  # stamp (ns) of the last sample taken

    def take(self, msg: JointStates, sec: int, nanosec: int) -> tuple[Outcome, Sample | None]:
        """What becomes of the message ``msg`` stamped ``sec`` s and ``nanosec`` ns, and its
        sample for the tracker (None unless TRACKED or RESTARTED). A skipped message changes
        nothing."""
        picked = self.pick.pick(msg)
        if picked is None:
            return Outcome.MISSING, None
        value, angle = picked
        if not (math.isfinite(value) and -MAX_ANGLE <= angle <= MAX_ANGLE
                and 0 <= nanosec < NANOSECONDS):
            return Outcome.INVALID, None
        t_ns = sec * NANOSECONDS + nanosec
        t = t_ns * 1e-9
        if self.angle_from_speed:
            angle = self.speed_angle.feed_sample(t, angle)
            if not -MAX_ANGLE <= angle <= MAX_ANGLE:
                self.speed_angle = SpeedAngle()
                angle = self.speed_angle.feed_sample(t, picked[1])
        jumped = self.last_ns is not None and t_ns < self.last_ns
        self.last_ns = t_ns
        if jumped:
            return Outcome.RESTARTED, Sample(t, self.unwrap.restart(angle), float(value))
        return Outcome.TRACKED, Sample(t, self.unwrap.unwrap(angle), float(value))
