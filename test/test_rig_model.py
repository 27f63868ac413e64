"""The rig model against closed forms, invariants and the paper's stated facts."""
import math

import numpy as np
import pytest

from kdf_analysis.orders.tracker import track
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.models.mechanism import dynamics
from kdf_sim.rig import core
from kdf_sim.rig import model as R


def energy(p, y):
    kinetic, potential = core.kinetic_and_potential(p, y)
    return kinetic + potential


def test_energy_balance_with_backlash_impacts_and_the_speed_controller():
    # Energy of the bodies and springs changes by the motor's work less what is dissipated
    # (coupling, mesh and bearing damping, Coulomb drag); the contact opens and closes
    # about a thousand times a second here.
    rig = R.DEFAULT_RIG
    p = rig.vector()
    p[core.REF_SPEED] = 600 * RPM
    y = rig.start_state(600 * RPM)
    e0, flanks = energy(p, y), set()
    for _ in range(50):
        core.integrate(p, y, 1e-5, 100)
        g = rig.design.geometry
        delta = g.r_pg * y[core.PLANET] - g.carrier * y[core.PHI]
        flanks.add(int(np.sign(delta)) if abs(delta) > rig.backlash / 2 else 0)
    balance = energy(p, y) - e0 - (y[core.WORK_MOTOR] - y[core.DISSIPATED])
    assert flanks == {-1, 0, 1}
    assert y[core.DISSIPATED] > 0 and abs(balance) < 1e-6 * e0


def test_stiff_mesh_without_play_reproduces_the_one_degree_of_freedom_mechanism():
    # Without play and with a stiff coupling to a large drive at constant speed, the torque
    # sensor reads the torque that drives the rigid mechanism, J' phidot^2 / 2 (plus the drag).
    rig = R.DEFAULT_RIG.with_values(backlash=0.0, mesh_stiffness=1e9, mesh_damping=2e3,
                                    coupling_stiffness=1e6, coupling_damping=50.0,
                                    drive_inertia=100.0, flywheel_damping=0.0,
                                    carrier_friction=0.0, carrier_damping=0.0)
    signals = R.simulate(rig, R.SpeedSchedule([0.0], [600.0]), 0.5, sample_rate=10000, step=1e-5,
                         settle=0.5)
    g, m = rig.design.geometry, rig.design.masses
    mechanism = dynamics(g, m, rig.eccentricity, rig.phase, signals['carrier_angle'])
    expected = mechanism.drive_torque(signals['carrier_speed'])
    amplitude = np.ptp(expected)
    assert amplitude > 50  # N m: a strong test
    assert np.max(np.abs(signals['torque_sensor'] - expected)) < 0.02 * amplitude


def test_the_contact_law_never_pulls_and_starts_without_a_jump():
    p = R.DEFAULT_RIG.vector()
    half = 0.5 * p[core.BACKLASH]
    assert core.mesh_force(p, 0.0, 1.0) == (0.0, 0.0)
    # Closing fast: the damping is held to the elastic force.
    force, _ = core.mesh_force(p, half + 1e-9, 1.0)
    assert 0 < force <= 2 * p[core.MESH_K] * 1e-9 + 1e-12
    assert core.mesh_force(p, half + 1e-6, -10.0)[0] == 0.0  # opening fast: no pulling
    assert core.mesh_force(p, -half - 1e-6, 10.0)[0] == 0.0
    assert core.mesh_force(p, -half - 1e-6, 0.0)[0] == pytest.approx(-p[core.MESH_K] * 1e-6)


def test_first_mode_against_the_two_inertia_closed_form_and_the_paper():
    rig = R.DEFAULT_RIG.with_values(eccentricity=0.0)
    g, m = rig.design.geometry, rig.design.masses
    j2 = rig.carrier_inertia + dynamics(g, m, 0.0, 0.0, np.zeros(1)).inertia[0]
    j1, k = rig.drive_inertia, rig.coupling_stiffness
    closed = math.sqrt(k * (j1 + j2) / (j1 * j2)) / (2 * math.pi)
    modes = R.rig_modes(rig, 600)
    # Two inertias on the coupling; the mesh compliance and the speed controller move it by
    # parts in 1e5.
    assert modes.eigenfrequencies_hz[0] == pytest.approx(closed, rel=1e-4)
    # The paper: the first rig eigenfrequency is excited by the 3rd order at about 1100 rpm.
    first = R.rig_modes(R.DEFAULT_RIG, 1100).eigenfrequencies_hz[0]
    assert first == pytest.approx(3 * 1100 / 60, rel=0.02)


def test_the_third_order_of_the_torque_peaks_at_1100_rpm_and_the_main_order_is_the_1_5th():
    rig = R.DEFAULT_RIG
    amplitudes = {}
    for rpm in (600, 950, 1100, 1250):
        s = R.simulate(rig, R.SpeedSchedule([0.0], [rpm]), 0.6, sample_rate=5000, settle=1.5)
        estimates = track(s['time'], s['carrier_angle'], s['torque_sensor'], [1.5, 3.0, 4.5])
        amplitudes[rpm] = np.mean([e.amplitudes for e in estimates], axis=0)
    assert amplitudes[1100][1] > 2 * max(amplitudes[950][1], amplitudes[1250][1])
    # 600 rpm, e = 4 mm (Fig. 9(a)): the 1.5th order dominates the torque, tens of N m.
    assert 20 < amplitudes[600][0] < 200 and amplitudes[600][0] > 5 * amplitudes[600][1]


def test_step_convergence_of_what_the_rig_measures():
    # The contact makes the motion sensitive (impacts), so convergence is judged on the
    # orders of the torque and the RMS of the mesh force, against a 5 us reference.
    results = {}
    for step in (5e-6, 5e-5):
        s = R.simulate(R.DEFAULT_RIG, R.SpeedSchedule([0.0], [1100.0]), 0.6, sample_rate=5000,
                       step=step, settle=1.5)
        estimates = track(s['time'], s['carrier_angle'], s['torque_sensor'], [1.5, 3.0, 4.5])
        results[step] = (np.mean([e.amplitudes for e in estimates], axis=0),
                         np.sqrt(np.mean(s['mesh_force'] ** 2)))
    assert results[5e-5][0] == pytest.approx(results[5e-6][0], rel=1e-3)
    # The mesh force's RMS over 0.6 s of rattling is itself a statistic of a sensitive motion:
    # rounding alone moves it by a few 1e-3.
    assert results[5e-5][1] == pytest.approx(results[5e-6][1], rel=1e-2)


def test_bad_parameters_name_the_field():
    with pytest.raises(InputError, match='rig.coupling_stiffness'):
        R.DEFAULT_RIG.with_values(coupling_stiffness=-1.0)
    with pytest.raises(InputError, match='rig.eccentricity'):
        R.DEFAULT_RIG.with_values(eccentricity=0.02)
    with pytest.raises(InputError, match='rig.spring'):
        R.DEFAULT_RIG.with_values(spring=1.0)
