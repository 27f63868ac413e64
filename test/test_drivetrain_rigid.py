"""A drivetrain under a harmonic engine torque against the rigid-body closed form and
its energy balance (the path of engine 'harmonic' of the sim)."""
import math

import pytest

from kdf_sim.common.units import RPM
from kdf_sim.dynamics.drivetrain import Driveline, build_drivetrain
from kdf_sim.dynamics.steady import steady_state
from kdf_sim.models.engine import HarmonicTorque

SOFT = Driveline(clutch_stiffness=1.0, clutch_damping=0.0)


def test_speed_fluctuation_matches_the_rigid_body_closed_form():
    # Under an order-k torque A cos(k phi) at mean speed W, a free inertia J oscillates in
    # speed with amplitude A / (J k W) (the soft clutch leaves the crankshaft free).
    amplitude, order, speed_rpm = 50.0, 1.5, 2000.0
    model = build_drivetrain(HarmonicTorque(0.0, [(order, amplitude, 0.0)]), 'smf', driveline=SOFT)
    state = steady_state(model, speed_rpm * RPM, 1.0, order, max_cycles=40)
    inertia = SOFT.crankshaft + SOFT.smf_flywheel
    expected = amplitude / (inertia * order * speed_rpm * RPM) / RPM
    assert state.main_order_speed_rpm['crankshaft'] == pytest.approx(expected, rel=5e-3)


def test_energy_balance_closes_under_a_harmonic_torque():
    engine = HarmonicTorque(120.0, [(1.5, 300.0, 0.4), (3.0, 80.0, 1.0)])
    model = build_drivetrain(engine, 'dmf')
    speed = 1500 * RPM
    model.set_operating_point(speed, 1.0)
    model.start(speed)
    stored0 = model.kinetic_energy() + model.potential_energy()
    model.advance(5e-5, 20000)
    work, load, dissipated = model.energy_accounts()
    stored = model.kinetic_energy() + model.potential_energy()
    assert work == pytest.approx(120.0 * 1.0 * speed, rel=0.01)  # mean power of the mean torque
    assert stored - stored0 == pytest.approx(work + load - dissipated,
                                             abs=1e-7 * (abs(work) + abs(load)))
    assert math.isfinite(stored)


def test_the_model_reports_its_torques_against_closed_forms():
    engine = HarmonicTorque(120.0, [(1.5, 300.0, 0.4)])
    model = build_drivetrain(engine, 'smf')
    speed, load = 1500 * RPM, 0.8
    model.set_operating_point(speed, load)
    model.start(speed)
    crank, gearbox = model.index('crankshaft'), model.index('gearbox_input')
    model.y[crank] = 1.3
    model.y[model.n + crank] = speed + 2.0
    # The gas torque is the engine's at the crank angle (tabulated on 2880 points).
    assert model.gas_torque(crank) == pytest.approx(engine.torque(1.3, load=load), abs=5e-3)
    assert model.gas_torque(gearbox) == 0.0
    # A harmonic torque has no oscillating masses, and an SMF no KDF.
    assert model.mass_torque(crank, 50.0) == 0.0
    assert math.isnan(model.compensation_torque(50.0))
    # The clutch damper: stiffness times twist plus damping times its rate.
    d = Driveline()
    clutch = model.spring_into(gearbox)
    twist = model.y[crank] - model.y[gearbox]
    rate = model.speed(crank) - model.speed(gearbox)
    assert model.spring_torque(clutch) == pytest.approx(d.clutch_stiffness * twist
                                                        + d.clutch_damping * rate, rel=1e-12)
    # The dyno at its reference speed with its integrator at 0 takes the mean torque.
    assert model.dyno_torque() == pytest.approx(model.mean_torque(load)) == 120.0 * load
    vehicle = build_drivetrain(engine, 'smf', load_side='vehicle')
    assert math.isnan(vehicle.dyno_torque())
