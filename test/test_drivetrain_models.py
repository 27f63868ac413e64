"""The drivetrain models: energy balance, closed forms, and the KDF's compensation."""

import numpy as np
import pytest

from kdf_control.scheduling.synthesis import engine_demand, period_angles, synthesise
from kdf_sim.common.units import RPM
from kdf_sim.dynamics.drivetrain import (
    DEVICES,
    Driveline,
    build_crankshaft_chain,
    build_drivetrain,
)
from kdf_sim.dynamics.steady import steady_state
from kdf_sim.models.designs import I3_DESIGN
from kdf_sim.models.engine import harmonic_analysis
from kdf_sim.models.engines import builtin_engine
from kdf_sim.models.mechanism import dynamics

ENGINE = builtin_engine('i3_1l0_turbo')


def chain(speed):
    from kdf_sim.models.crankshaft import MENDES_CRANKSHAFT
    return build_crankshaft_chain(builtin_engine('mendes2008_6cyl'), MENDES_CRANKSHAFT, speed)


@pytest.mark.parametrize('device, load_side', [(d, 'dyno') for d in DEVICES]
                         + [('kdf', 'vehicle'), ('chain', 'dyno')])
def test_energy_balance_closes(device, load_side):
    # Stored (kinetic + spring) energy gained = work of the engine + work of the load - dissipated.
    speed = 1800 * RPM
    if device == 'chain':
        model = chain(speed)
    else:
        model = build_drivetrain(ENGINE, device, I3_DESIGN, load_side=load_side)
    model.set_operating_point(speed, 1.0)
    model.set_actuators(0.002, 1.0)
    model.start(speed * 0.97)  # off the operating point: the dyno works, the springs swing
    stored0 = model.kinetic_energy() + model.potential_energy()
    flow = 0.0
    step = 1e-5 if device == 'chain' else 5e-5  # the chain's modes reach 3 kHz
    for _ in range(50):
        model.advance(step, round(1e-2 / step))
        engine, load, dissipated = model.energy_accounts()
        flow = max(flow, abs(engine) + abs(load) + dissipated)
    stored = model.kinetic_energy() + model.potential_energy()
    engine, load, dissipated = model.energy_accounts()
    assert dissipated > 0 and engine > 0
    assert stored - stored0 == pytest.approx(engine + load - dissipated, abs=1e-7 * flow)


def test_free_crankshaft_follows_the_rigid_body_closed_form():
    # With a very soft clutch the crankshaft is a free inertia J under the engine torque:
    # main-order speed amplitude T_k / (J k Omega) (the oscillating masses add their own
    # inertia torque, which has no 1.5th order in a 3-cylinder). At zero load the mean
    # torque is zero, so the soft clutch carries nothing and its slow mode stays quiet.
    soft = Driveline(clutch_stiffness=1.0, clutch_damping=0.0)
    model = build_drivetrain(ENGINE, 'smf', driveline=soft)
    speed = 2500 * RPM
    state = steady_state(model, speed, 0.0, 1.5, max_step=5e-5, max_cycles=60)
    _, orders, amplitudes, _ = harmonic_analysis(
        lambda a: ENGINE.gas_torques(a, speed, 0.0).sum(axis=0),
                                                 max_order=6, points=5760)
    inertia = soft.crankshaft + soft.smf_flywheel
    expected = amplitudes[orders == 1.5][0] / (inertia * 1.5 * speed) / RPM
    # The undamped 0.4 Hz mode of the soft clutch never settles: it moves the mean speed
    # a little, not the main order.
    assert state.mean_speed_rpm['crankshaft'] == pytest.approx(2500, rel=2e-3)
    assert state.main_order_speed_rpm['crankshaft'] == pytest.approx(expected, rel=0.02)


def test_kdf_at_zero_eccentricity_is_a_single_mass_flywheel():
    speed = 2200 * RPM
    kdf = build_drivetrain(ENGINE, 'kdf', I3_DESIGN)
    mechanism = dynamics(I3_DESIGN.geometry, I3_DESIGN.masses, 0.0, 0.0,
                         np.array([0.0])).inertia[0]
    d = Driveline()
    smf = build_drivetrain(ENGINE, 'smf',
                           driveline=Driveline(smf_flywheel=d.kdf_carrier + mechanism))
    a = steady_state(kdf, speed, 1.0, 1.5, eccentricity=0.0, tolerance=1e-10, max_cycles=1000)
    b = steady_state(smf, speed, 1.0, 1.5, tolerance=1e-10, max_cycles=1000)
    assert a.converged and b.converged
    for name in ('crankshaft', 'gearbox_input'):
        assert a.main_order_speed_rpm[name] == pytest.approx(b.main_order_speed_rpm[name],
                                                             rel=1e-6)


@pytest.mark.parametrize('speed_rpm, load', [(2000, 1.0), (3000, 0.5), (1400, 0.3)])
def test_kdf_with_synthesised_settings_cancels_the_main_order(speed_rpm, load):
    speed = speed_rpm * RPM
    phi = period_angles(I3_DESIGN)
    fit = synthesise(I3_DESIGN, phi, engine_demand(ENGINE, speed, load, phi), speed)
    assert not fit.active_bounds
    model = build_drivetrain(ENGINE, 'kdf', I3_DESIGN)
    off = steady_state(model, speed, load, 1.5, eccentricity=0.0)
    on = steady_state(model, speed, load, 1.5, eccentricity=fit.values['eccentricity'],
                      phase=fit.values['phase'])
    # The paper: at this setting the main order of the crankshaft vibration vanishes.
    assert on.main_order_speed_rpm['crankshaft'] < 0.1 * off.main_order_speed_rpm['crankshaft']
    gearbox = 'gearbox_input'
    assert on.main_order_speed_rpm[gearbox] < 0.1 * off.main_order_speed_rpm[gearbox]


def test_centrifugal_pendulum_oscillates_at_its_tuning_order():
    # On a rotor spinning at Omega, a pendulum of length r pivoted at R swings at
    # sqrt(R / r) Omega for small amplitudes (Thomson: centrifugal field instead of gravity).
    from kdf_sim.dynamics.assembly import Assembly
    a = Assembly()
    rotor = a.node('rotor', 1e6)
    pendulum = a.pendulum('p', rotor, 0.25, 0.09, 0.04)
    model = a.build()
    speed = 200.0
    model.y[model.n + rotor] = speed
    model.y[pendulum] = 0.01
    h = 1e-6
    samples = model.record(h, 10, 20000)
    angle = samples[:, pendulum]
    crossings = np.flatnonzero((angle[:-1] < 0) & (angle[1:] >= 0))
    period = (crossings[-1] - crossings[0]) * 10 * h / (len(crossings) - 1)
    assert 2 * np.pi / period == pytest.approx(np.sqrt(0.09 / 0.04) * speed, rel=1e-3)


def test_linear_modes_of_a_pendulum_follow_its_order_with_speed():
    # Linearised about steady rotation, the same pendulum's mode is sqrt(R / r) times the
    # speed (the rotor's inertia large), and at rest it is no mode at all.
    from kdf_sim.dynamics.assembly import Assembly
    from kdf_sim.dynamics.modes import linear_modes
    a = Assembly()
    rotor = a.node('rotor', 1e6)
    a.pendulum('p', rotor, 0.25, 0.09, 0.04)
    model = a.build()
    for speed in (100.0, 300.0):
        frequencies, _ = linear_modes(model, speed=speed)
        assert frequencies * 2 * np.pi == pytest.approx([np.sqrt(0.09 / 0.04) * speed], rel=1e-6)
    assert linear_modes(model)[0].size == 0


def test_the_oscillating_masses_are_the_engines_not_the_kdfs():
    # The same crankshaft state in an SMF and a KDF drivetrain: the engine's inertia torque is
    # the same in both; the KDF's own is reported apart.
    speed, acceleration = 2000 * RPM, 300.0
    torques = {}
    for device in ('smf', 'kdf'):
        model = build_drivetrain(ENGINE, device, I3_DESIGN)
        model.set_operating_point(speed, 1.0)
        model.set_actuators(0.002, 0.3)
        model.start(speed)
        crank = model.index('crankshaft')
        model.y[crank] = 0.7
        torques[device] = (model.mass_torque(crank, acceleration),
                           model.compensation_torque(acceleration))
    assert torques['kdf'][0] == pytest.approx(torques['smf'][0], rel=1e-12)
    assert torques['smf'][0] != 0.0 and np.isnan(torques['smf'][1])
    assert np.isfinite(torques['kdf'][1]) and torques['kdf'][1] != 0.0
