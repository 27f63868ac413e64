import math

import pytest

from kdf_sim.common.validation import InputError
from kdf_sim.models.actuator import Actuator


def test_first_order_response_matches_exponential():
    a = Actuator('e', 0.0, 1.0, rate_limit=1e6, time_constant=0.1)
    a.set_command(0.5)
    for _ in range(100):
        a.step(0.001)
    assert a.position == pytest.approx(0.5 * (1 - math.exp(-1.0)), rel=1e-9)
    assert not a.rate_limited


def test_rate_limit_gives_a_ramp_and_end_stops_hold():
    a = Actuator('e', 0.0, 0.01, rate_limit=0.002, time_constant=0.001)
    assert a.set_command(0.02)  # beyond the travel: held at the end stop
    assert a.command == 0.01
    for _ in range(1000):  # 1 s at 2 mm/s
        a.step(0.001)
    assert a.position == pytest.approx(0.002, rel=1e-9)
    assert a.rate == pytest.approx(0.002) and a.rate_limited
    for _ in range(10000):
        a.step(0.001)
    assert a.position == pytest.approx(0.01)


def test_bad_limits_are_rejected():
    with pytest.raises(InputError, match='e.rate_limit'):
        Actuator('e', 0.0, 1.0, rate_limit=0.0, time_constant=0.1)
    with pytest.raises(InputError, match='e.high'):
        Actuator('e', 1.0, 0.0, rate_limit=1.0, time_constant=0.1)
