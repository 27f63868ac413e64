"""The ideal transfer function (paper eq. 3-7) against closed forms and invariants."""
import math

import numpy as np
import pytest

from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.models.engine import HarmonicTorque
from kdf_sim.models.transfer import ideal_transfer


def sine(amplitude, order):
    return lambda phi: amplitude * np.sin(order * phi)


def test_small_amplitude_limit():
    # M_c = A sin(n phi): psi - phi -> -A sin(n phi) / (I Omega^2 n^2), amplitude
    # A / (I Omega^2 n^2).
    inertia, speed, order = 0.2, 2000 * RPM, 1.5
    errors = []
    for amplitude in (4.0, 8.0, 16.0):
        t = ideal_transfer(sine(amplitude, order), inertia, speed, 2 * math.pi / order)
        limit = amplitude / (inertia * speed ** 2 * order ** 2)
        assert t.feasible
        assert t.psi_minus_phi_pp / 2 == pytest.approx(limit, rel=1e-5)
        assert np.allclose(t.psi - t.phi, -limit * np.sin(order * t.phi), atol=2e-3 * limit)
        errors.append(abs(t.psi_minus_phi_pp / 2 - limit) / limit)
    # The departure from the limit is of second order in the amplitude (the first-order
    # term is a second harmonic, which leaves the peak-to-peak value alone).
    assert errors[1] / errors[0] == pytest.approx(4.0, rel=0.1)
    assert errors[2] / errors[1] == pytest.approx(4.0, rel=0.1)


def test_reference_case_of_the_research_note():
    # I = 0.2 kg m^2, 1700 rpm, order 1.5, M_c = -150 sin(1.5 phi): C1 = 1.0316778 (computed
    # independently in shared/notes/research/physics.md, section 5.2).
    t = ideal_transfer(sine(-150.0, 1.5), 0.2, 1700 * RPM, 2 * math.pi / 1.5)
    assert t.c1 == pytest.approx(1.0316778, abs=2e-7)


@pytest.mark.parametrize('harmonics', [
    [(1.5, 200.0, 0.0)], [(1.5, 300.0, 0.4), (3.0, 120.0, -1.0), (4.5, 40.0, 2.0)]])
def test_round_trip_eq7_to_eq3_and_periodicity(harmonics):
    engine = HarmonicTorque(55.0, harmonics)  # the mean is not compensated: it is removed
    t = ideal_transfer(engine.torque, 0.1, 1700 * RPM, engine.period, points=20001)
    assert t.feasible and t.mean_removed == pytest.approx(55.0, abs=1e-9)
    assert t.psi[0] == 0.0 and t.psi[-1] == pytest.approx(t.period, abs=1e-10)
    assert t.dpsi[-1] == pytest.approx(t.dpsi[0], abs=1e-9)  # psi' periodic as well
    demand = engine.torque(t.phi) - 55.0
    recomputed = t.recomputed_torque()
    scale = np.max(np.abs(demand))
    assert np.max(np.abs(recomputed[1:-1] - demand[1:-1])) < 1e-5 * scale
    assert t.ddpsi * t.dpsi * 0.1 * (1700 * RPM) ** 2 == pytest.approx(demand, abs=1e-9 * scale)


def test_firing_period_and_full_cycle_give_the_same_transfer_function():
    # A 3-cylinder four-stroke repeats every 4 pi / 3; over the full cycle 4 pi the transfer
    # function must be the same, three times over.
    engine = HarmonicTorque(0.0, [(1.5, 250.0, 0.3), (3.0, 80.0, 1.0)])
    short = ideal_transfer(engine.torque, 0.1, 1500 * RPM, 4 * math.pi / 3, points=6001)
    full = ideal_transfer(engine.torque, 0.1, 1500 * RPM, 4 * math.pi, points=18001)
    assert full.c1 == pytest.approx(short.c1, rel=1e-9)
    assert np.allclose(full.psi[:6001], short.psi, atol=1e-9)
    assert full.psi_minus_phi_pp == pytest.approx(short.psi_minus_phi_pp, rel=1e-6)


def test_an_infeasible_demand_is_reported_with_the_speed_and_inertia_that_make_it_feasible():
    demand, period, inertia = sine(3000.0, 1.5), 2 * math.pi / 1.5, 0.05
    t = ideal_transfer(demand, inertia, 300 * RPM, period)
    assert not t.feasible and math.isnan(t.c1) and math.isnan(t.psi_minus_phi_pp)
    assert ideal_transfer(demand, inertia, t.min_feasible_speed * 1.001, period).feasible
    assert not ideal_transfer(demand, inertia, t.min_feasible_speed * 0.999, period).feasible
    assert ideal_transfer(demand, t.min_feasible_inertia * 1.002, 300 * RPM, period).feasible
    assert not ideal_transfer(demand, t.min_feasible_inertia * 0.998, 300 * RPM, period).feasible
    near = ideal_transfer(demand, inertia, t.min_feasible_speed * 1.0001, period)
    assert near.dpsi.min() < 0.05  # at the limit the flywheel almost stops


def test_bad_input_names_the_field():
    with pytest.raises(InputError, match='period: 3 rad is not a period'):
        ideal_transfer(sine(1.0, 1.5), 0.1, 100.0, 3.0)
    with pytest.raises(InputError, match='inertia'):
        ideal_transfer(sine(1.0, 1.5), -0.1, 100.0, 2 * math.pi / 1.5)
