"""Kinematics of the double crank with cycloidal-crank input against the paper's facts
and closed forms."""
import math

import numpy as np
import pytest

from kdf_sim.common.validation import InputError
from kdf_sim.models.mechanism import Geometry, check_assembly, kinematics

# i = 1.5 (a three-cylinder engine's main order), carrier 60 mm, rod 80 mm, crank 70 mm.
GEOMETRY = Geometry(r_cg=0.036, r_pg=0.024, crank_radius=0.070, rod_length=0.080)
PHI = np.linspace(0.0, 4 * math.pi, 40001)


def test_zero_eccentricity_is_a_conventional_flywheel():
    k = kinematics(GEOMETRY, 0.0, 0.7, PHI)
    offset = k.psi - PHI
    assert np.ptp(offset) < 1e-12
    assert np.allclose(k.dpsi, 1.0, atol=1e-12) and np.allclose(k.ddpsi, 0.0, atol=1e-12)


@pytest.mark.parametrize('branch', [1, -1])
@pytest.mark.parametrize('e, beta', [(0.002, 0.0), (0.008, 1.1), (0.024, -2.0)])
def test_psi_minus_phi_has_the_period_two_pi_over_i(e, beta, branch):
    g = Geometry(0.036, 0.024, 0.070, 0.080, branch)
    period = 2 * math.pi / g.ratio
    phi = np.linspace(0.0, 3 * period, 997)
    here, there = kinematics(g, e, beta, phi), kinematics(g, e, beta, phi + period)
    assert np.allclose(there.psi - here.psi, period, atol=1e-12)
    assert np.allclose(there.dpsi, here.dpsi, atol=1e-9)
    assert np.ptp(here.psi - phi) > 0.5 * e / g.carrier


def test_eccentricity_equal_to_planet_radius_moves_c_between_rest_and_twice_the_carrier_speed():
    # Paper: with e = r_pg the instantaneous centre P of the planet is at the pin once per
    # planet turn, so v_C runs between 0 and 2 k phidot.
    phidot = 150.0
    k = kinematics(Geometry(0.036, 0.024, 0.090, 0.110), 0.024, 0.0, PHI)
    speed = np.abs(k.dc) * phidot
    assert speed.min() == pytest.approx(0.0, abs=1e-6 * GEOMETRY.carrier * phidot)
    assert speed.max() == pytest.approx(2 * GEOMETRY.carrier * phidot, rel=1e-6)
    assert np.all(speed <= 2 * GEOMETRY.carrier * phidot * (1 + 1e-12))


def test_analytic_derivatives_match_finite_differences():
    k = kinematics(GEOMETRY, 0.006, 0.4, PHI)
    h = PHI[1] - PHI[0]
    inner = slice(2, -2)
    pairs = ((k.psi, k.dpsi), (k.dpsi, k.ddpsi), (k.c, k.dc), (k.dc, k.ddc), (k.d, k.dd),
             (np.unwrap(k.rod_angle), k.drod_angle), (k.drod_angle, k.ddrod_angle))
    for value, derivative in pairs:
        numeric = np.gradient(value, h)
        scale = np.max(np.abs(derivative))
        assert np.max(np.abs(numeric[inner] - derivative[inner])) < 1e-6 * scale
    # Point positions: B on the carrier circle, D on the crank circle, CD the rod length.
    assert np.allclose(np.abs(k.b), GEOMETRY.carrier)
    assert np.allclose(np.abs(k.d), GEOMETRY.crank_radius)
    assert np.allclose(np.abs(k.d - k.c), GEOMETRY.rod_length)
    assert np.allclose(np.abs(k.c - k.b), 0.006)


def test_small_eccentricity_amplitude_matches_the_first_order_closed_form():
    # psi - phi = const + e (sin chi / k + B'(k) cos chi) + O(e^2), B(rho) the arccos term.
    a, rod, kk = GEOMETRY.crank_radius, GEOMETRY.rod_length, GEOMETRY.carrier
    u = (a * a + kk * kk - rod * rod) / (2 * a * kk)
    dbeta = -(1 / (2 * a) - (a * a - rod * rod) / (2 * a * kk ** 2)) / math.sqrt(1 - u * u)
    errors = []
    for e in (0.0005, 0.001, 0.002):
        amplitude = np.ptp(kinematics(GEOMETRY, e, 0.0, PHI).psi - PHI) / 2
        first_order = e * math.sqrt(1 / kk ** 2 + dbeta ** 2)
        errors.append(abs(amplitude - first_order))
        assert amplitude == pytest.approx(first_order, rel=0.02)
    # The error is of higher order in e: halving e at least quarters it (the e^2 term
    # is a second harmonic, which moves the peak-to-peak value only at third order here).
    assert errors[1] / errors[0] > 3.0
    assert errors[2] / errors[1] > 3.0


def test_a_mechanism_that_cannot_assemble_is_named():
    with pytest.raises(InputError) as error:
        kinematics(Geometry(0.036, 0.024, 0.070, 0.005), 0.004, 0.0, PHI)
    message = str(error.value)
    assert error.value.field == 'mechanism' and 'cannot assemble' in message
    assert 'rod_length 0.005 m' in message and 'eccentricity 0.004 m' in message
    with pytest.raises(InputError, match='eccentricity: must be in'):
        kinematics(GEOMETRY, 0.03, 0.0, PHI)  # beyond the planet radius
    with pytest.raises(InputError, match='mechanism.branch'):
        Geometry(0.036, 0.024, 0.07, 0.08, branch=0)


@pytest.mark.parametrize('rod_length', [0.005, 0.011, 0.0131, 0.05, 0.08, 0.1, 0.126, 0.1268, 0.2])
@pytest.mark.parametrize('e_max', [0.001, 0.003])
def test_the_static_assembly_check_agrees_with_the_kinematics_at_every_angle(rod_length, e_max):
    # k = 0.06, a = 0.07: the rod reaches |C| in [|a - l|, a + l]; C sweeps [k - e_max, k + e_max].
    # check_assembly decides from that closed form; the kinematics over angles and
    # eccentricities up to e_max must agree (the lengths straddle both toggle limits).
    geometry = Geometry(0.036, 0.024, 0.070, rod_length)
    def assembles_everywhere():
        try:
            for e in np.linspace(0.0, e_max, 7):
                kinematics(geometry, e, 0.0, np.linspace(0.0, 4 * math.pi, 2001))
        except InputError:
            return False
        return True
    try:
        check_assembly(geometry, e_max)
        static = True
    except InputError as error:
        assert error.field == 'mechanism' and f'rod_length {rod_length:g} m' in str(error)
        static = False
    assert static == assembles_everywhere()
