"""The signal taken from JointState samples for order tracking, live and out of a bag: the
joint's field and the shaft angle picked by name, and a wrapping position unwrapped."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from kdf_analysis.orders.joints import FIELDS, UNITS, JointPick, Unwrap


def sample(names, position, velocity, effort):
    return SimpleNamespace(name=list(names), position=list(position), velocity=list(velocity),
                           effort=list(effort))


MSG = sample(['crankshaft', 'flywheel', 'carrier'], [1.0, 2.0, 3.0], [10.0, 20.0, 30.0],
             [100.0, 200.0, 300.0])


def test_fields_and_their_units():
    assert FIELDS == ('position', 'velocity', 'effort')
    assert UNITS == {'position': 'rad', 'velocity': 'rad/s', 'effort': 'N m'}


@pytest.mark.parametrize('pick, expected', [
    (JointPick('crankshaft', 'velocity'), (10.0, 1.0)),  # the angle of the tracked joint
    (JointPick('carrier', 'effort', 'crankshaft'), (300.0, 1.0)),
    (JointPick('flywheel', 'position', 'carrier'), (2.0, 3.0)),
    (JointPick('carrier', 'effort', angle_from_speed=True), (300.0, 30.0)),  # its velocity
])
def test_the_value_and_the_angle_are_picked_by_name(pick, expected):
    assert pick.pick(MSG) == expected


@pytest.mark.parametrize('msg', [
    sample(['flywheel'], [1.0], [1.0], [1.0]),  # the joint missing
    sample(['crankshaft'], [], [], []),  # arrays shorter than the names
    sample(['crankshaft', 'carrier'], [1.0, 2.0], [1.0, 2.0], [1.0]),
])
def test_a_sample_without_the_signal_is_none(msg):
    assert JointPick('carrier', 'effort', 'crankshaft').pick(msg) is None


@pytest.mark.parametrize('period', [2 * math.pi, 4 * math.pi])
def test_a_wrapping_position_is_unwrapped_to_the_shaft_angle(period):
    # A shaft at 300 rad/s sampled at 1 kHz: 0.3 rad a sample, wrapped at 2 pi or 4 pi.
    angle = 0.2 + 300.0 * np.arange(0.0, 1.0, 1e-3)
    unwrap = Unwrap()
    unwrapped = [unwrap.unwrap(float(a)) for a in np.mod(angle, period)]
    assert unwrapped == pytest.approx(angle, abs=1e-9)


def test_forward_steps_are_kept_however_large():
    # An unwrapped position sampled sparsely: 5 rad a sample is motion, not a wrap.
    angle = 5.0 * np.arange(20)
    unwrap = Unwrap()
    assert [unwrap.unwrap(float(a)) for a in angle] == pytest.approx(angle, abs=0.0)


def test_a_restart_starts_again_from_the_position():
    unwrap = Unwrap()
    for a in (6.0, 0.1, 0.5):  # one wrap: 2 pi added
        last = unwrap.unwrap(a)
    assert last == pytest.approx(0.5 + 2 * math.pi)
    assert unwrap.restart(0.2) == 0.2  # a bag that loops: time and angle start again
    assert unwrap.unwrap(0.4) == pytest.approx(0.4)
