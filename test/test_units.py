"""Units and angles: the conversions against their definitions, wrap_phase against its
defining properties (range, equivalence, arrays)."""
import math

import numpy as np
import pytest

from kdf_sim.common.units import CYCLE, DEG, REVOLUTION, RPM, wrap_phase


def test_conversions_match_their_definitions():
    assert 60 * RPM == pytest.approx(2 * math.pi)  # one revolution per minute
    assert 180 * DEG == pytest.approx(math.pi)
    assert CYCLE == pytest.approx(2 * REVOLUTION)  # a four-stroke cycle: two revolutions


@pytest.mark.parametrize('period', [REVOLUTION, CYCLE, 2 * math.pi / 1.5])
def test_wrap_phase_is_the_equivalent_angle_in_the_half_open_range(period):
    angles = np.linspace(-7.3 * period, 5.1 * period, 2001)
    for angle in angles:
        wrapped = wrap_phase(float(angle), period)
        assert -period / 2 <= wrapped < period / 2
        turns = (angle - wrapped) / period
        assert turns == pytest.approx(round(turns), abs=1e-9)


def test_wrap_phase_keeps_a_phase_in_range_and_takes_the_lower_end_of_the_range():
    assert wrap_phase(0.0) == 0.0
    assert wrap_phase(1.0) == pytest.approx(1.0, abs=1e-15)
    assert wrap_phase(-1.0) == pytest.approx(-1.0, abs=1e-15)
    assert wrap_phase(1.5 * math.pi) == pytest.approx(-0.5 * math.pi)
    assert wrap_phase(5.0, CYCLE) == pytest.approx(5.0, abs=1e-15)
    assert wrap_phase(8.0, CYCLE) == pytest.approx(8.0 - CYCLE)
    # +period/2 and -period/2 are the same phase; the range holds the lower one.
    assert wrap_phase(math.pi) == pytest.approx(-math.pi)
    assert wrap_phase(-math.pi) == pytest.approx(-math.pi)


def test_wrap_phase_works_elementwise_on_arrays():
    period = 2 * math.pi / 1.5
    angles = np.array([[-20.0, -3.0, 0.0], [2.5, 9.0, 100.0]])
    wrapped = wrap_phase(angles, period)
    assert isinstance(wrapped, np.ndarray) and wrapped.shape == angles.shape
    assert np.array_equal(wrapped, [[wrap_phase(float(a), period) for a in row] for row in angles])
