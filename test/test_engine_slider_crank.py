"""Engine excitation: slider crank, oscillating masses, firing order, cylinder pressure,
against closed forms and the first law."""
import math
from functools import partial

import numpy as np
import pytest

from kdf_sim.common.units import CYCLE, DEG, RPM
from kdf_sim.common.validation import InputError
from kdf_sim.models.engine import SliderCrankEngine, harmonic_analysis
from kdf_sim.models.engines import ENGINES, builtin_engine
from kdf_sim.models.pressure import (
    AMBIENT,
    Cylinder,
    MeasuredPressure,
    SingleZonePressure,
    Wiebe,
    read_trace,
)

POINTS = 5760  # a multiple of the pressure grid and of every cylinder spacing: exact cancellation


def cylinder(rod_ratio=0.3, mass=0.5):
    return Cylinder(bore=0.08, crank_radius=0.045, rod_length=0.045 / rod_ratio,
                    compression_ratio=12.0, oscillating_mass=mass)


def single_zone(c):
    return SingleZonePressure(c, Wiebe(-10 * DEG, 50 * DEG), polytropic=1.33, boost=0.8e5,
                              boost_speed=200.0)


def test_slider_crank_travel_and_its_analytic_derivatives():
    c = cylinder()
    alpha = np.linspace(0.0, CYCLE, 40001)
    x, dx, ddx = c.stroke(alpha)
    assert x[0] == pytest.approx(0.0, abs=1e-15) and x[10000] == pytest.approx(2 * c.crank_radius)
    h = alpha[1] - alpha[0]
    assert np.max(np.abs(np.gradient(x, h) - dx)[2:-2]) < 1e-7 * c.crank_radius
    assert np.max(np.abs(np.gradient(dx, h) - ddx)[2:-2]) < 1e-7 * c.crank_radius


def mass_orders(engine, speed=300.0):
    _, orders, amplitudes, _ = harmonic_analysis(
        lambda a: engine.mass_torques(a, speed).sum(axis=0), max_order=6, points=POINTS)
    scale = engine.cylinder.oscillating_mass * engine.cylinder.crank_radius ** 2 * speed ** 2
    return orders, amplitudes / scale


def test_oscillating_mass_torque_of_one_cylinder_matches_the_series():
    # T = -m r^2 w^2 [lambda/4 (-sin a) + 1/2 sin 2a + 3 lambda/4 sin 3a + O(lambda^2)].
    lam = 0.05
    one = SliderCrankEngine('one', cylinder(lam), (1,), single_zone(cylinder(lam)))
    orders, amplitude = mass_orders(one)
    for order, expected in ((1.0, lam / 4), (2.0, 0.5), (3.0, 3 * lam / 4)):
        assert amplitude[orders == order][0] == pytest.approx(expected, abs=2 * lam ** 2)
    assert np.all(amplitude[orders % 1 == 0.5] < 1e-12)  # a single cylinder: integer orders only


def test_three_cylinders_have_no_mass_torque_at_the_1_5th_order_and_four_add_the_second():
    c = cylinder(0.3)
    three = SliderCrankEngine('i3', c, (1, 2, 3), single_zone(c))
    orders, amplitude = mass_orders(three)
    assert amplitude[orders == 1.5][0] < 1e-12
    assert np.all(amplitude[(orders != 3.0) & (orders != 6.0)] < 1e-10)
    assert amplitude[orders == 3.0][0] == pytest.approx(3 * 3 * 0.3 / 4, rel=0.1)
    four = SliderCrankEngine('i4', c, (1, 3, 4, 2), single_zone(c))
    orders, amplitude = mass_orders(four)
    assert amplitude[orders == 2.0][0] == pytest.approx(4 * 0.5, rel=0.3 ** 2)
    assert np.all(amplitude[orders % 2 != 0] < 1e-10)


@pytest.mark.parametrize('name', ['i3_1l0_turbo', 'i4_2l0_turbo_diesel', 'mendes2008_6cyl'])
def test_firing_order_cancels_every_order_that_is_not_a_multiple_of_the_main_order(name):
    engine = builtin_engine(name)
    for speed_rpm, load in ((1200, 1.0), (2500, 0.4)):
        torque = partial(engine.torque, speed=speed_rpm * RPM, load=load)
        mean, orders, amplitudes, _ = harmonic_analysis(torque, max_order=12, points=POINTS)
        multiple = np.isclose(np.mod(orders, engine.main_order), 0) | np.isclose(
            np.mod(orders, engine.main_order), engine.main_order)
        main = amplitudes[orders == engine.main_order][0]
        assert main > 0.5 * abs(mean)
        assert np.all(amplitudes[~multiple] < 1e-9 * main), name


def test_motored_compression_is_polytropic():
    c = cylinder()
    model = single_zone(c)
    # On the tabulation grid (0.25 degree), closed and before combustion: p V^kappa constant
    # to the integrator's tolerance; between grid points to that of linear interpolation.
    grid = model.alpha[(model.alpha >= CYCLE - 150 * DEG) & (model.alpha <= CYCLE - 15 * DEG)]
    between = np.linspace(grid[0], grid[-1], 977)
    for alpha, tolerance in ((grid, 1e-8), (between, 2e-5)):
        p = model.pressure(alpha, 100.0, 0.3)
        pv = p * c.volume(alpha)[0] ** model.polytropic
        assert np.ptp(pv) < tolerance * pv.mean()
    v_ivc, _ = c.volume(-150 * DEG)
    motored_tdc = model.intake(100.0, 0.3) * (v_ivc / c.volume(0.0)[0]) ** model.polytropic
    assert model.pressure_with_heat(0.0, 100.0, 0.3, 0.0) == pytest.approx(motored_tdc, rel=1e-8)


def test_single_zone_pressure_obeys_the_first_law():
    # Over the closed part: released heat = (V dp + kappa p dV) / (kappa - 1), integrated.
    c = cylinder()
    model = single_zone(c)
    alpha = np.linspace(-150 * DEG, 130 * DEG, 200001)
    heat = 400.0
    p = (model.pressure_with_heat(alpha, 100.0, 1.0, heat)
         - model.pressure_with_heat(alpha, 100.0, 1.0, 0.0))
    v, dv = c.volume(alpha)
    dp = np.gradient(p, alpha)
    released = np.trapezoid((v * dp + model.polytropic * p * dv) / (model.polytropic - 1), alpha)
    burned = model.wiebe.fraction(130 * DEG) * heat
    assert released == pytest.approx(burned, rel=2e-3)
    end = model.wiebe.start + model.wiebe.duration
    assert model.wiebe.fraction(end) == pytest.approx(1 - math.exp(-5))


def test_mean_torque_is_the_indicated_work_per_cycle_and_follows_the_full_load_curve():
    engine = builtin_engine('i4_2l0_turbo_diesel')
    alpha = np.linspace(0.0, CYCLE, 288001)
    for speed_rpm in (800, 1500, 2500, 4000):
        speed = speed_rpm * RPM
        p = engine.pressure_model.pressure(alpha, speed, 1.0)
        v, _ = engine.cylinder.volume(alpha)
        # The loop integral of p dV (the crankcase term closes to 0).
        work = np.trapezoid(p - AMBIENT, v)
        full = engine.full_load_torque(speed)
        assert engine.mean_torque(speed, 1.0) == pytest.approx(engine.cylinders * work / CYCLE,
                                                               rel=1e-3)
        assert engine.mean_torque(speed, 1.0) == pytest.approx(full, rel=1e-6)
        assert engine.mean_torque(speed, 0.5) == pytest.approx(0.5 * full, rel=0.02)


def test_measured_trace_of_the_6_cylinder_is_read_and_scaled_by_its_peak_curve():
    engine = builtin_engine('mendes2008_6cyl')
    model = engine.pressure_model
    alpha = np.linspace(0.0, CYCLE, 7201)
    for speed_rpm, peak_mpa in ((1000, 14.28), (2551, 5.9)):
        p = model.pressure(alpha, speed_rpm * RPM, 1.0)
        assert p.max() / 1e6 == pytest.approx(peak_mpa, rel=0.02)
        # The peak just after firing TDC.
        assert alpha[np.argmax(p)] / DEG == pytest.approx(8.0, abs=3.0)
    # Below full load the compression is kept and the combustion part shrinks.
    full, half = model.pressure(alpha, 1700 * RPM, 1.0), model.pressure(alpha, 1700 * RPM, 0.5)
    assert np.all(half <= full + 1e-9) and half.max() < full.max()
    compression = (alpha > CYCLE - 100 * DEG) & (alpha < CYCLE - 60 * DEG)
    assert np.allclose(half[compression], full[compression])


def test_bad_engine_input_is_named(tmp_path):
    c = cylinder()
    with pytest.raises(InputError, match='engine.firing_order'):
        SliderCrankEngine('x', c, (1, 2, 2), single_zone(c))
    with pytest.raises(InputError, match='cylinder.rod_length'):
        Cylinder(0.08, 0.045, 0.04, 10.0, 0.5)
    with pytest.raises(InputError, match="'v8' is not a built-in engine"):
        builtin_engine('v8')
    bad = tmp_path / 'trace.csv'
    bad.write_text('angle;p\n0;1\n10;x\n')
    with pytest.raises(InputError, match='trace.csv:3'):
        read_trace(bad)
    with pytest.raises(InputError, match='pressure.trace'):
        MeasuredPressure(c, [0.0, 1.0], [1e5, 2e5])
    assert set(ENGINES) == {'i3_1l0_turbo', 'i4_2l0_turbo_diesel', 'mendes2008_6cyl'}
