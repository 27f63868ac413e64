"""The signal order tracking takes from ``sensor_msgs/JointState`` samples, live or out of a
bag: the value of one joint's field and the shaft angle from another joint's position (or its
velocity), and the unwrapping of a position that wraps."""
import math
from collections.abc import Sequence
from typing import Protocol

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
        """The unwrapped angle (rad) of the next sample's position ``angle`` (rad)."""
        if self.last is not None and angle < self.last - math.pi:
            self.offset += REVOLUTION * round((self.last - angle) / REVOLUTION)
        self.last = angle
        return float(angle) + self.offset

    def restart(self, angle: float) -> float:
        """Starts again at the position ``angle`` (rad): a time that jumped back (a bag that
        loops), not a wrap; returns it."""
        self.last = angle
        self.offset = 0.0
        return float(angle)
