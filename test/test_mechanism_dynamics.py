"""Dynamics of the mechanism: reduced inertia, drive torque, rod force, against the
paper's equations, kinetic energy and virtual work."""
import math

import numpy as np
import pytest

from kdf_sim.common.validation import InputError
from kdf_sim.models.mechanism import Geometry, Masses, dynamics, kinematics, rod_force

GEOMETRY = Geometry(r_cg=0.036, r_pg=0.024, crank_radius=0.070, rod_length=0.080)
MASSES = Masses(flywheel=0.12, planet_mass=0.8, planet_inertia=2e-4, pin_mass=0.1, rod_mass=0.25,
                rod_inertia=1.5e-4, rod_centre=0.4, counterweight_inertia=1e-3)
PHI = np.linspace(0.0, 4 * math.pi, 20001)


def test_flywheel_alone_gives_the_paper_compensation_torque():
    speed = 1700 * math.pi / 30
    d = dynamics(GEOMETRY, Masses(flywheel=0.12), 0.005, 0.3, PHI)
    k = d.kinematics
    assert np.allclose(d.drive_torque(speed), 0.12 * k.dpsi * k.ddpsi * speed ** 2, rtol=1e-12,
                       atol=1e-9)
    # eq. 2 with an acceleration: I psi'^2 phiddot + I psi' psi'' phidot^2.
    assert np.allclose(d.drive_torque(speed, 50.0),
                       0.12 * (k.dpsi ** 2 * 50.0 + k.dpsi * k.ddpsi * speed ** 2))


def test_reduced_inertia_is_twice_the_kinetic_energy_of_all_bodies():
    # Bodies moved in time at uniform crank speed, their velocities by central differences in
    # time.
    speed, dt = 200.0, 1e-7
    t = PHI / speed
    e, beta = 0.006, 0.4
    d = dynamics(GEOMETRY, MASSES, e, beta, PHI)
    ahead = kinematics(GEOMETRY, e, beta, PHI + speed * dt)
    behind = kinematics(GEOMETRY, e, beta, PHI - speed * dt)

    def velocity(f):
        return (f(ahead) - f(behind)) / (2 * dt)

    centre = MASSES.rod_centre
    energy = 0.5 * (MASSES.flywheel * velocity(lambda k: k.psi) ** 2
                    + MASSES.planet_mass * np.abs(velocity(lambda k: k.b)) ** 2
                    + MASSES.planet_inertia * ((1 + GEOMETRY.ratio) * speed) ** 2
                    + MASSES.counterweight_inertia * speed ** 2
                    + MASSES.pin_mass * np.abs(velocity(lambda k: k.c)) ** 2
                    + MASSES.rod_mass * np.abs(velocity(lambda k: k.c + centre * (k.d - k.c))) ** 2
                    + MASSES.rod_inertia * velocity(lambda k: np.unwrap(k.rod_angle)) ** 2)
    assert np.allclose(0.5 * d.inertia * speed ** 2, energy, rtol=1e-7)
    assert t[-1] > 0
    slope_error = np.abs(np.gradient(d.inertia, PHI) - d.dinertia)[2:-2]
    assert np.max(slope_error) < 1e-6 * np.max(np.abs(d.dinertia))


def test_free_motion_conserves_energy():
    # No torque: J phiddot + J' phidot^2 / 2 = 0, so J(phi) phidot^2 stays constant (RK4).
    e, beta, speed = 0.008, 0.0, 150.0

    def f(y):
        d = dynamics(GEOMETRY, MASSES, e, beta, np.array([y[0]]))
        return np.array([y[1], -0.5 * d.dinertia[0] * y[1] ** 2 / d.inertia[0]])

    y, h = np.array([0.0, speed]), 2e-5
    j0 = dynamics(GEOMETRY, MASSES, e, beta, np.array([0.0])).inertia[0]
    energies, speeds = [], []
    for _ in range(4000):
        k1 = f(y)
        k2 = f(y + h / 2 * k1)
        k3 = f(y + h / 2 * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        j = dynamics(GEOMETRY, MASSES, e, beta, np.array([y[0]])).inertia[0]
        energies.append(0.5 * j * y[1] ** 2)
        speeds.append(y[1])
    assert max(abs(np.array(energies) / (0.5 * j0 * speed ** 2) - 1)) < 1e-9
    assert np.ptp(speeds) > 1e-3 * speed  # the speed does vary with the inertia


def test_rod_force_closes_the_virtual_work_and_gives_the_paper_lever():
    speed, e = 2000 * math.pi / 30, 0.003
    d = dynamics(GEOMETRY, Masses(flywheel=0.12), e, 0.0, PHI)
    k = d.kinematics
    force = rod_force(k, 0.12, speed)
    u = (k.d - k.c) / np.abs(k.d - k.c)
    torque = d.drive_torque(speed)
    # Power into the rod at C equals the power the crank puts in (massless planet and rod).
    assert np.allclose(torque, -force * np.real(np.conj(u) * k.dc),
                       atol=1e-9 * np.max(np.abs(torque)))
    # Paper: M is about (k + e) x F_rod = C x F_rod, to O(i e / k); the planet sees only
    # e x F_rod.
    # (The rod pulls C towards D with force F u; the crank holds against its moment about A.)
    lever = -force * np.imag(np.conj(k.c) * u)
    bound = 2 * GEOMETRY.ratio * e / GEOMETRY.carrier * np.max(np.abs(torque))
    assert np.max(np.abs(torque - lever)) < bound
    planet = np.abs(force * np.imag(np.conj(k.c - k.b) * u))
    assert np.max(planet) < 0.2 * np.max(np.abs(torque))


def test_bad_masses_are_named():
    with pytest.raises(InputError, match='masses.flywheel'):
        Masses(flywheel=0.0)
    with pytest.raises(InputError, match='masses.rod_centre'):
        Masses(flywheel=0.1, rod_centre=1.5)
