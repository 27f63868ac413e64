"""The periodic steady state by harmonic balance: against a closed form, against the
time-domain steady state it replaces (same model, same damping) and against openTorsion's
linear forced response (an independent peer)."""
import math
from dataclasses import replace

import numpy as np
import pytest

from kdf_sim.common.units import CYCLE, RPM
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics.assembly import Assembly
from kdf_sim.dynamics.drivetrain import attach_engine, build_crankshaft_chain, build_drivetrain
from kdf_sim.dynamics.periodic import periodic_steady_state
from kdf_sim.dynamics.steady import steady_state
from kdf_sim.dynamics.sweep import _chain_time_point
from kdf_sim.models.crankshaft import MENDES_CRANKSHAFT
from kdf_sim.models.engine import HarmonicTorque
from kdf_sim.models.engines import builtin_engine

ENGINE = builtin_engine('mendes2008_6cyl')
ETA = np.full(len(MENDES_CRANKSHAFT.stiffnesses), MENDES_CRANKSHAFT.loss_factor)


def test_one_inertia_on_the_dyno_is_a_forced_damped_oscillator():
    # One body on the dynamometer, whose PI loop is a damper g and a spring k_i to the
    # reference rotation: X = F / (k_i - J w^2 + i w (c + g)) for a harmonic torque F.
    inertia, damping, bandwidth = 0.5, 3.0, 20.0
    order, amplitude, phase = 1.5, 0.005, 0.7  # small: its angle-dependence stays negligible
    a = Assembly()
    node = a.node('rotor', inertia, damping)
    attach_engine(a, HarmonicTorque(10.0, [(order, amplitude, phase)]), [node])
    a.dyno(node, inertia, bandwidth)
    model = a.build()
    gain, integral = model.load_par[2], model.load_par[3]
    # At the speed where the order meets the oscillator's natural frequency, and off it.
    for speed in (math.sqrt(integral / inertia) / order, 150.0):
        state = periodic_steady_state(model, speed, 1.0, harmonics=16)
        w = order * speed
        expected = amplitude * np.exp(1j * phase) / (integral - inertia * w * w
                                                     + 1j * w * (damping + gain))
        x = state.angles[0, round(2 * order)]
        assert abs(x) == pytest.approx(abs(expected), rel=1e-5)
        assert np.angle(x / expected) == pytest.approx(0.0, abs=1e-5)
        # The dynamometer takes the mean torque less the damper's drag of the mean speed.
        assert state.dyno_torque == pytest.approx(10.0 - damping * speed, rel=1e-9)


@pytest.mark.parametrize('speed_rpm', [1200.0, 2166.0, 2500.0])
def test_harmonic_balance_matches_the_time_domain_on_the_mendes_chain(speed_rpm):
    # The same model (shaft damping frozen at the main order: the time domain has one
    # frequency) both ways, near the 6th-order resonance (2166 rpm) and off it. Enough
    # harmonics to reach the chain's highest mode (3 kHz) at every speed: orders to 127.5.
    model = build_crankshaft_chain(ENGINE, MENDES_CRANKSHAFT, speed_rpm * RPM)
    state = periodic_steady_state(model, speed_rpm * RPM, 1.0, harmonics=256)
    time = _chain_time_point((ENGINE, MENDES_CRANKSHAFT, speed_rpm, 1.0, 12.0))
    assert state.converged and time['converged']
    # What is left: the RK4 step (0.06 of the 3 kHz period) and the time domain's
    # convergence (1e-6 of the speed between cycles).
    assert state.sum_of_orders() == pytest.approx(time['vibratory'], rel=1e-3)
    largest = max(time['half'].values())
    for name, value in state.half_peak_to_peak().items():
        assert value == pytest.approx(time['half'][name], rel=2e-3, abs=2e-4 * largest)
    assert state.speed_amplitude('flywheel', 3.0) / RPM == pytest.approx(time['flywheel'],
                                                                         rel=1e-3)


@pytest.mark.parametrize('speed_rpm', [1200.0, 2166.0, 2500.0])
def test_linear_case_matches_opentorsion(speed_rpm):
    ot = pytest.importorskip('opentorsion')
    # Constant inertias (the variable ones' amplitude set to zero), the gas torques at the
    # nominal angle: a linear model, which openTorsion solves harmonic by harmonic; the loss
    # factor evaluated at each harmonic as its ICE example does.
    speed = speed_rpm * RPM
    model = build_crankshaft_chain(ENGINE, replace(MENDES_CRANKSHAFT,
                                                   inertias_include_masses=False), speed)
    model.vi_values[:] = 0.0
    model.vi_slopes[:] = 0.0
    state = periodic_steady_state(model, speed, 1.0, ETA, harmonics=64, tolerance=1e-10,
                                  nominal_excitation=True)
    disks = [ot.Disk(i, model.inertia[i], c=model.damping[i]) for i in range(model.n)]
    # The dynamometer's PI loop: a damper and a spring to the reference rotation.
    last = model.n - 1
    disks[last] = ot.Disk(last, model.inertia[last], c=model.damping[last] + model.load_par[2],
                          k=model.load_par[3])
    shafts = [ot.Shaft(s.upstream, s.downstream, None, None, k=s.stiffness, I=0.0)
              for s in model.springs]
    assembly = ot.Assembly(shafts, disk_elements=disks)
    stiffness = assembly.K - np.diag([d.k for d in disks])

    def damping(w):
        return MENDES_CRANKSHAFT.loss_factor / w * stiffness + np.diag([d.c for d in disks])
    orders = np.arange(1, 25) / 2
    excitation = ot.PeriodicExcitation(assembly.dofs, orders * speed)
    # The forcing's orders from the tables sampled densely: no aliasing onto them.
    samples = 16 * model.tt_tables.shape[1]
    angle = np.arange(samples) * (CYCLE / samples)
    grid = np.arange(model.tt_tables.shape[1]) * (CYCLE / model.tt_tables.shape[1])
    for node, offset, table in zip(model.tt_node, model.tt_offset, model.tt_tables, strict=True):
        torque = np.interp(np.mod(angle - offset, CYCLE), grid, table, period=CYCLE)
        c = np.fft.rfft(torque)[1:25] * 2 / samples
        excitation.add_sines(int(node), orders * speed, np.abs(c), np.angle(c))
    _, peer = assembly.vibratory_torque(excitation, C_func=damping)
    elastic = [np.sum(np.abs(s.stiffness * (state.angles[s.upstream, 1:25]
                                            - state.angles[s.downstream, 1:25])))
               for s in model.springs]
    # The same linear system, the same forcing but for the dense sampling's aliasing.
    assert elastic == pytest.approx(list(peer), rel=1e-6)


def test_harmonic_balance_refuses_what_it_cannot_solve():
    model = build_drivetrain(builtin_engine('i3_1l0_turbo'), 'dmf')
    with pytest.raises(InputError, match='arc_spring has a second stage'):
        periodic_steady_state(model, 2000 * RPM, 1.0)
    chain = build_crankshaft_chain(ENGINE, MENDES_CRANKSHAFT, 2000 * RPM)
    with pytest.raises(InputError, match='loss_factors: needs one per spring'):
        periodic_steady_state(chain, 2000 * RPM, 1.0, ETA[:3])
    with pytest.raises(InputError, match='speed'):
        periodic_steady_state(chain, 0.0, 1.0)


def test_a_rigid_smf_drivetrain_matches_its_time_domain_steady_state():
    # Harmonic balance on a drivetrain model, not only a chain: the rigid crankshaft with
    # the single mass flywheel behind the clutch damper.
    engine = builtin_engine('i3_1l0_turbo')
    model = build_drivetrain(engine, 'smf')
    speed = 2500 * RPM
    state = periodic_steady_state(model, speed, 1.0, harmonics=64)
    time = steady_state(model, speed, 1.0, 1.5, tolerance=1e-8, max_cycles=2000)
    assert time.converged
    for name in ('crankshaft', 'gearbox_input'):
        assert state.speed_amplitude(name, 1.5) / RPM == pytest.approx(
            time.main_order_speed_rpm[name], rel=2e-3)
