import math

import pytest
from kdf_sim.engine import HarmonicTorque
from kdf_sim.validation import InputError


def test_torque_is_mean_plus_cosines_scaled_by_load():
    engine = HarmonicTorque(100.0, [(1.5, 200.0, 0.3), (3.0, 50.0, -1.0)])
    phi = 0.7
    expected = 100 + 200 * math.cos(1.5 * phi + 0.3) + 50 * math.cos(3 * phi - 1.0)
    assert engine.torque(phi) == pytest.approx(expected)
    assert engine.torque(phi, load=0.5) == pytest.approx(expected / 2)
    assert engine.mean_torque(0.0, 0.5) == 50.0


@pytest.mark.parametrize('orders, period', [
    ([1.5], 2 * math.pi / 1.5), ([1.5, 3.0], 2 * math.pi / 1.5), ([2.0, 4.0, 6.0], math.pi),
    ([0.5, 1.5], 4 * math.pi), ([1.0, 1.5], 4 * math.pi), ([2.0, 3.0], 2 * math.pi)])
def test_period_is_that_of_the_fundamental(orders, period):
    engine = HarmonicTorque(0.0, [(k, 1.0, 0.0) for k in orders])
    assert engine.period == pytest.approx(period)
    for phi in (0.1, 1.3, 2.9):
        assert engine.torque(phi + engine.period) == pytest.approx(engine.torque(phi), abs=1e-9)


def test_config_form_and_its_errors():
    engine = HarmonicTorque.from_config({'mean': 0.0, 'harmonics': [{'order': 1.5, 'amplitude': 200.0}]})
    assert engine.harmonics == [(1.5, 200.0, 0.0)]
    with pytest.raises(InputError) as error:
        HarmonicTorque.from_config({'mean': 0.0, 'harmonics': [{'order': -1, 'amplitude': 1.0}]})
    assert error.value.field == 'torque.harmonics[0].order'
    with pytest.raises(InputError, match='torque.offset: unknown key'):
        HarmonicTorque.from_config({'offset': 1.0})
