"""Command shaping: saturation, dead band, rate limits, fall-back ramp."""
import math

import numpy as np
import pytest

from kdf_control.supervision.shaping import CommandShaper
from kdf_sim.common.units import wrap_phase
from kdf_sim.common.validation import InputError


def shaper(**options):
    args = dict(eccentricity_max=0.003, eccentricity_rate=0.01, phase_rate=2.0,
                dead_band_eccentricity=1e-5, dead_band_phase=0.01, fallback_rate=0.02,
                phase_period=2 * math.pi / 1.5)
    args.update(options)
    return CommandShaper(**args)


def test_rate_limits_give_ramps_and_saturation_holds_the_travel():
    s = shaper()
    e, _ = s.update(0.1, 0.01, 0.0)  # beyond the travel: held at e_max, reached at 10 mm/s
    assert e == pytest.approx(0.001) and s.saturated
    for _ in range(10):
        e, _ = s.update(0.1, 0.01, 0.0)
    assert e == pytest.approx(0.003)
    _, phase = s.update(0.1, 0.0, 1.0)
    assert phase == pytest.approx(0.2)  # 2 rad/s


def test_dead_band_holds_small_changes_of_the_target():
    s = shaper()
    for _ in range(100):
        e, phase = s.update(0.01, 0.002, 0.5)
    # The target itself is reached.
    assert e == pytest.approx(0.002) and phase == pytest.approx(0.5)
    for _ in range(10):
        e, phase = s.update(0.01, 0.002 + 5e-6, 0.5 + 0.005)
    assert e == pytest.approx(0.002) and phase == pytest.approx(0.5)
    for _ in range(10):
        e, _ = s.update(0.01, 0.0021, 0.5)
    assert e == pytest.approx(0.0021)


def test_phase_takes_the_short_way_round_its_circle():
    period = 2 * math.pi / 1.5
    s = shaper()
    for _ in range(200):
        _, phase = s.update(0.01, 0.001, period / 2 - 0.05)
    assert phase == pytest.approx(period / 2 - 0.05)
    _, phase = s.update(0.01, 0.001, -period / 2 + 0.05)  # 0.1 rad ahead across the wrap
    # Forward by 0.02 rad towards the wrap (the long way back would give period / 2 - 0.07).
    assert phase == pytest.approx(period / 2 - 0.03)


def test_phase_stays_continuous_across_the_period_boundary():
    """A table phase of i = 2 crossing +pi/2, where it is stored as -pi/2 (the same
    mechanism): the command goes on past pi/2 instead of jumping a period, which the
    actuator would have to turn through."""
    period = math.pi
    s = CommandShaper(eccentricity_max=0.006, eccentricity_rate=0.02, phase_rate=3.0,
                      phase_period=period)
    s.take_over(0.003, 1.4)
    commands = []
    for k in range(400):
        table = wrap_phase(1.4 + 0.001 * k, period)  # 1.4 .. 1.8 rad, wrapped at pi / 2
        commands.append(s.update(0.001, 0.003, table)[1])
    steps = np.abs(np.diff(commands))
    assert steps.max() < 3.0 * 0.001 + 1e-12  # never more than the rate limit allows
    assert commands[-1] == pytest.approx(1.4 + 0.001 * 399, abs=1e-3)
    # Beyond the travel the command steps back by a period, into it.
    s.take_over(0.003, math.pi + 0.2)
    assert s.phase == pytest.approx(0.2)


def test_fall_back_ramps_to_zero_at_its_rate():
    s = shaper()
    for _ in range(100):
        s.update(0.01, 0.003, 0.3)
    e, phase = s.fall_back(0.05)
    assert e == pytest.approx(0.002) and phase == pytest.approx(0.3)
    e, _ = s.fall_back(1.0)
    assert e == 0.0


def test_bad_limits_are_named():
    with pytest.raises(InputError, match='limits.eccentricity_rate'):
        shaper(eccentricity_rate=0.0)
    with pytest.raises(InputError, match='dead_band.phase'):
        shaper(dead_band_phase=-1.0)


def test_take_over_starts_from_the_actuators_without_a_step():
    s = shaper()
    s.take_over(0.0025, 2 * math.pi / 1.5 + 0.3)  # a phase one period on: the same phase
    assert (s.eccentricity, s.phase) == (pytest.approx(0.0025), pytest.approx(0.3))
    e, phase = s.update(0.001, 0.0025, 0.3)
    assert (e, phase) == (pytest.approx(0.0025), pytest.approx(0.3))
    s.take_over(0.01, 0.0)  # beyond the travel: held at its end
    assert s.eccentricity == 0.003
