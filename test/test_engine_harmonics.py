import math

import numpy as np
import pytest

from kdf_sim.common.validation import InputError
from kdf_sim.models.engine import HarmonicTorque, harmonic_analysis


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
    engine = HarmonicTorque.from_config({'mean': 0.0,
                                         'harmonics': [{'order': 1.5, 'amplitude': 200.0}]})
    assert engine.harmonics == [(1.5, 200.0, 0.0)]
    with pytest.raises(InputError) as error:
        HarmonicTorque.from_config({'mean': 0.0, 'harmonics': [{'order': -1, 'amplitude': 1.0}]})
    assert error.value.field == 'torque.harmonics[0].order'
    with pytest.raises(InputError, match='torque.offset: unknown key'):
        HarmonicTorque.from_config({'offset': 1.0})


def test_harmonic_analysis_recovers_orders_amplitudes_and_phases():
    engine = HarmonicTorque(120.0, [(0.5, 10.0, 0.2), (1.5, 300.0, -0.7), (3.0, 80.0, 2.5),
                                    (7.5, 5.0, -3.0)])
    mean, orders, amplitudes, phases = harmonic_analysis(engine.torque, max_order=8.0)
    assert mean == pytest.approx(120.0)
    assert list(orders) == [k / 2 for k in range(1, 17)]
    expected = {0.5: (10.0, 0.2), 1.5: (300.0, -0.7), 3.0: (80.0, 2.5), 7.5: (5.0, -3.0)}
    for order, amplitude, phase in zip(orders, amplitudes, phases, strict=True):
        want_amplitude, want_phase = expected.get(order, (0.0, None))
        assert amplitude == pytest.approx(want_amplitude, abs=1e-9)
        if want_phase is not None:
            assert phase == pytest.approx(want_phase, abs=1e-12)
    # Any torque, not only harmonic ones: a square wave has the odd multiples at 4/(pi n).
    square = lambda phi: np.sign(np.sin(1.5 * phi))  # noqa: E731
    _, orders, amplitudes, _ = harmonic_analysis(square, max_order=6.0, points=2 ** 16)
    assert amplitudes[orders == 1.5][0] == pytest.approx(4 / math.pi, rel=1e-3)
    assert amplitudes[orders == 4.5][0] == pytest.approx(4 / (3 * math.pi), rel=1e-3)
    assert amplitudes[orders == 3.0][0] == pytest.approx(0.0, abs=1e-3)
    with pytest.raises(InputError, match='points'):
        harmonic_analysis(engine.torque, max_order=8.0, points=16)
