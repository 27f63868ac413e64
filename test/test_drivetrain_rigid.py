"""The single mass flywheel on a dynamometer against closed forms and its energy balance."""
import math

import numpy as np
import pytest
from kdf_sim.drivetrain import RigidDrivetrain
from kdf_sim.engine import HarmonicTorque
from kdf_sim.profile import RPM, Profile


def simulate(model, duration, dt):
    rows = []
    for _ in range(round(duration / dt)):
        s = model.sample()
        rows.append((s.time, s.joint_positions[0], s.speed, s.engine_torque, s.load_torque))
        model.step(dt)
    return np.array(rows)


def test_speed_fluctuation_matches_the_rigid_body_closed_form():
    # Under an order-k torque A cos(k phi) at mean speed W, a free inertia J oscillates in
    # speed with amplitude A / (J k W); the slow dynamometer loop changes that by
    # (bandwidth / excitation frequency)^2, far below the tolerance.
    amplitude, order, speed_rpm, inertia = 50.0, 1.5, 2000.0, 0.15
    model = RigidDrivetrain(HarmonicTorque(80.0, [(order, amplitude, 0.0)]), Profile.constant(speed_rpm, 1.0),
                            inertia_crankshaft=0.05, inertia_flywheel=0.10, bandwidth=0.5)
    rows = simulate(model, 4.0, 2.5e-5)
    last_cycle = rows[rows[:, 1] >= rows[-1, 1] - 4 * math.pi]
    fluctuation = (last_cycle[:, 2].max() - last_cycle[:, 2].min()) / 2
    expected = amplitude / (inertia * order * speed_rpm * RPM)
    assert fluctuation == pytest.approx(expected, rel=5e-3)
    assert np.mean(last_cycle[:, 2]) == pytest.approx(speed_rpm * RPM, rel=1e-3)


def test_energy_balance_closes():
    # Kinetic energy gained = work of the engine - work taken by the dynamometer.
    model = RigidDrivetrain(HarmonicTorque(120.0, [(1.5, 300.0, 0.4), (3.0, 80.0, 1.0)]),
                            Profile([0.0, 2.0], [1000.0, 3000.0], [1.0, 1.0]))
    dt = 1e-5
    rows = simulate(model, 2.0, dt)
    power = (rows[:, 3] - rows[:, 4]) * rows[:, 2]
    work = np.trapezoid(power, dx=dt)
    kinetic = 0.5 * model.inertia * (rows[-1, 2] ** 2 - rows[0, 2] ** 2)
    assert kinetic == pytest.approx(work, rel=1e-6, abs=1e-6 * np.trapezoid(np.abs(power), dx=dt))


def test_sample_reports_the_cycle_angle_and_nan_for_absent_quantities():
    model = RigidDrivetrain(HarmonicTorque(0.0, [(1.5, 1.0, 0.0)]), Profile.constant(3000.0, 1.0))
    for _ in range(1000):
        model.step(1e-4)
    s = model.sample()
    assert 0.0 <= s.crank_angle < 4 * math.pi
    assert s.crank_angle == pytest.approx(math.fmod(s.joint_positions[0], 4 * math.pi))
    assert math.isnan(s.compensation_torque) and math.isnan(s.rod_force)
