"""``kdf design``: the fast settings of a candidate against the lookup table's synthesis and
a small-eccentricity closed form, the crankshaft's irregularity and the driveline mode's
stability against the time-domain drivetrain and Mathieu's equation, the bounds' errors, and
the front (assembly, limits checked at the synthesis's own settings and in the time domain,
non-domination, the built-in design beaten, reproducibility)."""
import math
from dataclasses import replace

import numpy as np
import pytest

from kdf_analysis.sizing_plots import compensated_map_plot, front_plot
from kdf_control.scheduling.sizing import (
    STABLE_BELOW,
    OperatingMap,
    SizingBounds,
    front_rows,
    map_residuals,
    size_kdf,
)
from kdf_control.scheduling.sizing_irregularity import CrankSide, irregularity
from kdf_control.scheduling.sizing_objectives import Problem, scaled_masses
from kdf_control.scheduling.sizing_settings import map_demand, on_map, response
from kdf_control.scheduling.table import build_table
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics.drivetrain import build_drivetrain
from kdf_sim.dynamics.steady import steady_state
from kdf_sim.models.designs import I3_DESIGN, I4_DESIGN, Design
from kdf_sim.models.engines import builtin_engine
from kdf_sim.models.mechanism import Masses, check_assembly, dynamics, rod_force

SPEEDS = np.array([1000.0, 1800.0, 2600.0, 4000.0])
LOADS = np.array([0.0, 0.5, 1.0])
SMALL_MAP = OperatingMap(SPEEDS, LOADS)
DEFAULT_MAP = OperatingMap(np.linspace(1000, 4000, 31), np.linspace(0, 1, 11))
# The i4 design the sizing chose before the irregularity constraint: 0.057 kg m^2 of
# mechanism, 0.127 kg m^2 on the crankshaft with the drivetrain's 0.07.
LIGHT_R_PG, LIGHT_ROD = 0.01256, 0.0999
LIGHT_I4 = replace(I4_DESIGN, geometry=replace(I4_DESIGN.geometry, r_cg=2 * LIGHT_R_PG,
                                               r_pg=LIGHT_R_PG, crank_radius=0.1051,
                                               rod_length=LIGHT_ROD),
                   masses=scaled_masses(I4_DESIGN, 0.0521, LIGHT_R_PG, LIGHT_ROD),
                   eccentricity_max=0.00593)


@pytest.fixture(scope='module')
def i4():
    return builtin_engine('i4_2l0_turbo_diesel')


@pytest.fixture(scope='module')
def front(i4):
    return size_kdf(i4, I4_DESIGN, SMALL_MAP, workers=1, seed=3, population=40,
                    generations=30)


def peaks_at_table_settings(design, engine, speeds, loads):
    """Largest |drive torque| and |rod force| over the map, from the mechanism's own
    functions at the eccentricity the lookup table's synthesis chose at each point."""
    table = build_table(design, speeds, loads, points=360, workers=1, engine=engine)
    phi = np.linspace(0.0, 2 * math.pi / design.geometry.ratio, 720, endpoint=False)
    torque = force = 0.0
    for i, n in enumerate(speeds):
        for j in range(len(loads)):
            d = dynamics(design.geometry, design.masses, table.eccentricity[i, j], 0.0, phi)
            speed = n * RPM
            torque = max(torque, np.max(np.abs(d.drive_torque(speed))))
            force = max(force, np.max(np.abs(rod_force(d.kinematics, design.masses.flywheel,
                                                       speed))))
    return table, torque, force


@pytest.mark.parametrize('design', [I3_DESIGN, I4_DESIGN], ids=['i3', 'i4'])
def test_fast_settings_match_the_lookup_tables_synthesis(design):
    engine = builtin_engine(design.engine)
    table, torque, force = peaks_at_table_settings(design, engine, SPEEDS, LOADS)
    amplitude, residual = map_residuals(engine, design, SMALL_MAP)
    # The table's residual is relative to the demand's main order: the same least squares
    # solved by scipy over 360 angles must leave the same main order, to 0.1 % of the demand.
    assert np.max(np.abs(residual - table.main_order_residual * amplitude) / amplitude) < 1e-3
    demand = map_demand(engine, SPEEDS, LOADS, SMALL_MAP.weight, design.geometry.ratio)
    figures = on_map(response(design), demand)
    assert np.max(np.abs(figures.eccentricity - table.eccentricity)) < 1e-3 * \
        design.eccentricity_max
    assert figures.drive_torque == pytest.approx(torque, rel=5e-3)
    assert figures.rod_force == pytest.approx(force, rel=5e-3)
    # Some points saturate the travel and some do not: both branches were compared.
    assert table.saturated.any() and not table.saturated.all()


def test_main_order_of_a_flywheel_alone_follows_the_small_eccentricity_closed_form():
    # psi - phi = arg(k + e exp(j chi)) + s acos(u(|k + e exp(j chi)|)) ~ e R sin(chi + theta)
    # with R^2 = 1/k^2 + acos'(k)^2, so the main order of I psi' psi'' Omega^2 is
    # I i^2 e R Omega^2 to first order in e.
    design = replace(I4_DESIGN, masses=Masses(flywheel=0.1), eccentricity_max=2e-5)
    g = design.geometry
    k, a, rod, i = g.carrier, g.crank_radius, g.rod_length, g.ratio
    u = (a * a + k * k - rod * rod) / (2 * a * k)
    du = 1 / (2 * a) - (a * a - rod * rod) / (2 * a * k * k)
    slope = -du / math.sqrt(1 - u * u)
    expected = 0.1 * i ** 2 * 2e-5 * math.sqrt(1 / k ** 2 + slope ** 2)
    main = abs(np.sum(response(design).coefficients[0]))  # the polynomial at e = e_max
    assert main == pytest.approx(expected, rel=1e-3)


def fast_point(design, speed_rpm, load):
    """The fast model's figures of ``design`` on its engine at one map point."""
    engine = builtin_engine(design.engine)
    demand = map_demand(engine, np.array([float(speed_rpm)]), np.array([float(load)]),
                        np.ones((1, 1)), design.geometry.ratio)
    return on_map(response(design), demand)


def time_domain(design, speed_rpm, load, eccentricity, phase, device='kdf'):
    """The crankshaft's (w_max - w_min) / w_mean over the last cycle of the drivetrain's
    steady state on the dyno, and whether it became periodic."""
    engine = builtin_engine(design.engine)
    model = build_drivetrain(engine, device, design)
    state = steady_state(model, speed_rpm * RPM, load, engine.main_order,
                         eccentricity=eccentricity, phase=phase, max_cycles=200)
    crank = state.samples[:, model.n + model.names.index('crankshaft')]
    return float(np.ptp(crank) / np.mean(crank)), state.converged


# (design, rpm, load, at e = 0 instead of the synthesis's setting). Low speed, full load,
# where the constraint binds (the first two saturate the travel): within -15 % .. +15 %; the
# estimate is low near the driveline's mode (i3 at 1000 rpm: the main order at 0.9 times
# twice the mode) and an upper bound above it (up to +45 % where the harmonics do not peak
# together, at small irregularities).
IRREGULARITY_CASES = [
    (I4_DESIGN, 1000, 1.0, False, 0.85, 1.15), (I3_DESIGN, 1000, 1.0, False, 0.85, 1.15),
    (I4_DESIGN, 1000, 1.0, True, 0.85, 1.15), (I3_DESIGN, 1000, 1.0, True, 0.85, 1.15),
    (I4_DESIGN, 1300, 1.0, False, 0.85, 1.15), (LIGHT_I4, 1100, 1.0, False, 0.85, 1.15),
    (I4_DESIGN, 2000, 1.0, False, 1.0, 1.45), (I3_DESIGN, 2000, 1.0, True, 1.0, 1.45),
    (I4_DESIGN, 2500, 0.5, True, 1.0, 1.45), (I3_DESIGN, 4000, 1.0, False, 1.0, 1.45),
]


@pytest.mark.parametrize('design, speed_rpm, load, rigid, low, high', IRREGULARITY_CASES)
def test_irregularity_estimate_against_the_time_domain(design, speed_rpm, load, rigid, low,
                                                       high):
    # At e = 0 the mechanism turns rigidly: a travel of 1 um is that for the fast model.
    fast = fast_point(replace(design, eccentricity_max=1e-6) if rigid else design, speed_rpm,
                      load)
    e, beta = (0.0, 0.0) if rigid else (fast.eccentricity[0, 0], fast.phase[0, 0])
    measured, periodic = time_domain(design, speed_rpm, load, e, beta)
    assert periodic and fast.multiplier[0, 0] < 1.0
    assert low * measured <= fast.irregularity[0, 0] <= high * measured


# (design, device, rpm, unstable): the driveline's first mode (15.9 Hz with the light
# design's 0.127 kg m^2, 13.1 Hz with the built-in's 0.176) pumped near twice its frequency.
# A single mass flywheel of 0.16 kg m^2 (a flywheel-only mechanism of 0.09 on the 0.07) is
# pumped so by the engine's torque alone.
SMF_I4 = replace(I4_DESIGN, masses=Masses(flywheel=0.09), eccentricity_max=1e-6)
STABILITY_CASES = [(LIGHT_I4, 'kdf', 1000, True), (LIGHT_I4, 'kdf', 1100, False),
                   (I4_DESIGN, 'kdf', 800, True), (I4_DESIGN, 'kdf', 1000, False),
                   (SMF_I4, 'smf', 850, True), (SMF_I4, 'smf', 1000, False),
                   (I3_DESIGN, 'kdf', 1100, False)]


@pytest.mark.parametrize('design, device, speed_rpm, unstable', STABILITY_CASES)
def test_driveline_mode_stability_against_the_time_domain(design, device, speed_rpm,
                                                          unstable):
    fast = fast_point(design, speed_rpm, 1.0)
    e, beta = fast.eccentricity[0, 0], fast.phase[0, 0]
    measured, periodic = time_domain(design, speed_rpm, 1.0, e, beta, device)
    assert (fast.multiplier[0, 0] >= 1.0) == unstable
    assert (fast.max_irregularity == math.inf) == unstable
    if unstable:  # the swing grows far past the rigid body's, or never settles
        assert not periodic or measured > 2 * fast.irregularity[0, 0]
    else:
        assert periodic and measured < 1.2 * fast.irregularity[0, 0]


@pytest.mark.parametrize('a, q', [(1.0, 0.05), (1.03, 0.05), (0.98, 0.05), (1.1, 0.05),
                                  (0.9, 0.05)])
def test_floquet_multiplier_follows_mathieus_equation(a, q):
    # x'' + (a - 2 q cos 2t) x = 0 near its first instability region: the multiplier over
    # the period pi is exp(pi mu), mu = sqrt(q^2 - (a - 1)^2) / 2 inside, 1 outside
    # (undamped: det = 1). Here t = i phi / 2: a = 4 k / (i^2 J W^2), q = 2 |R| / (i J W^2),
    # from a residual torque of the main order alone on a mechanism of no torque.
    ratio, speed, inertia = 2.0, 100.0, 0.1
    crank = CrankSide(inertia, a * ratio ** 2 * inertia * speed ** 2 / 4, 0.0)
    residual = np.array([[q * ratio * inertia * speed ** 2 / 2, 0, 0, 0]], dtype=complex)
    _, multiplier = irregularity(residual, np.zeros((1, 4), dtype=complex), np.zeros(1),
                                 np.array([speed]), ratio, crank)
    mu = math.sqrt(max(q * q - (a - 1) ** 2, 0.0)) / 2
    assert multiplier[0] == pytest.approx(math.exp(math.pi * mu), abs=2e-3)
    # Damped and unpumped: the free decay exp(-c T / 2 J) over one period T = 2 pi / (i W).
    _, decay = irregularity(np.zeros((1, 4), dtype=complex), np.zeros((1, 4), dtype=complex),
                            np.zeros(1), np.array([speed]), ratio,
                            CrankSide(inertia, crank.stiffness, 2.0))
    period = 2 * math.pi / (ratio * speed)
    assert decay[0] == pytest.approx(math.exp(-2.0 * period / (2 * inertia)), rel=1e-4)


def test_the_built_in_designs_keep_the_irregularity_limit_and_the_light_one_does_not():
    limit = SizingBounds().irregularity_limit
    for design in (I3_DESIGN, I4_DESIGN, LIGHT_I4):
        engine = builtin_engine(design.engine)
        demand = map_demand(engine, DEFAULT_MAP.speed_rpm, DEFAULT_MAP.load, DEFAULT_MAP.weight,
                            design.geometry.ratio)
        below = map_demand(engine, 1000 * STABLE_BELOW, DEFAULT_MAP.load,
                           np.ones((STABLE_BELOW.size, 11)), design.geometry.ratio)
        problem = Problem(base=design, demand=demand, bounds=SizingBounds(),
                          ratio=design.geometry.ratio, below=below)
        evaluation = problem.evaluate_designs([design])[0]
        figures = on_map(response(design), demand)
        # The light design's rigid-body irregularity is within the limit (0.164 at
        # 1000 rpm full load): its driveline mode is unstable there, and that excludes it.
        assert np.max(figures.irregularity) < limit
        if design is LIGHT_I4:
            assert evaluation.irregularity == math.inf and evaluation.violation[3] > 0
            assert not evaluation.feasible
        else:
            assert evaluation.feasible and evaluation.irregularity < limit


@pytest.mark.parametrize('field, kwargs', [
    ('design.bounds.crank_radius', {'crank_radius': (0.1, 0.05)}),
    ('design.bounds.rod_length[0]', {'rod_length': (-0.01, 0.1)}),
    ('design.bounds.flywheel', {'flywheel': 'heavy'}),
    ('design.bounds.r_pg[1]', {'r_pg': (0.01, math.nan)}),
    ('design.bounds.actuator_travel', {'actuator_travel': 0.0}),
    ('design.bounds.rod_force_limit', {'rod_force_limit': -1.0}),
    ('design.bounds.drive_torque_limit', {'drive_torque_limit': math.inf}),
    ('design.bounds.eccentricity_max', {'eccentricity_max': (0.007, 0.008)}),
    ('design.bounds.irregularity_limit', {'irregularity_limit': 0.0}),
    ('design.bounds.irregularity_limit', {'irregularity_limit': 2.5}),
    ('design.bounds.irregularity_limit', {'irregularity_limit': 'smooth'}),
])
def test_bounds_errors_name_the_field(field, kwargs):
    with pytest.raises(InputError) as error:
        SizingBounds(**kwargs)
    assert error.value.field == field


@pytest.mark.parametrize('field, kwargs', [
    ('crank_inertia', {'crank_inertia': 0.0}),
    ('driveline_stiffness', {'driveline_stiffness': math.nan}),
    ('driveline_damping', {'driveline_damping': -1.0}),
])
def test_crank_side_errors_name_the_field(i4, field, kwargs):
    with pytest.raises(InputError) as error:
        size_kdf(i4, I4_DESIGN, SMALL_MAP, population=4, generations=1, **kwargs)
    assert error.value.field == field


@pytest.mark.parametrize('field, args', [
    ('design.map.speed_rpm', ([2000.0, 1000.0], LOADS)),
    ('design.map.load', (SPEEDS, [0.0, 1.5])),
    ('design.map.weight', (SPEEDS, LOADS, np.ones((3, 4)))),
    ('design.map.weight', (SPEEDS, LOADS, -np.ones((4, 3)))),
])
def test_map_errors_name_the_field(field, args):
    with pytest.raises(InputError) as error:
        OperatingMap(*args)
    assert error.value.field == field


def test_map_weights_are_normalised():
    weight = np.arange(12.0).reshape(4, 3)
    assert OperatingMap(SPEEDS, LOADS, weight).weight == pytest.approx(weight / 66.0)
    assert SMALL_MAP.weight == pytest.approx(np.full((4, 3), 1 / 12))


def test_every_front_point_assembles_keeps_its_travel_and_limits(front, i4):
    bounds = SizingBounds()
    assert front.points and all(p.feasible for p in front.points)
    for p in front.points:
        d, g = p.design, p.design.geometry
        check_assembly(g, d.eccentricity_max)
        assert g.ratio == pytest.approx(i4.main_order, rel=1e-12)
        assert d.eccentricity_max <= min(g.r_pg, bounds.actuator_travel) * (1 + 1e-12)
        for name, (low, high) in (('flywheel', bounds.flywheel), ('r_pg', bounds.r_pg),
                                  ('crank_radius', bounds.crank_radius),
                                  ('rod_length', bounds.rod_length)):
            value = d.masses.flywheel if name == 'flywheel' else getattr(g, name)
            assert low <= value <= high
        assert p.max_rod_force <= bounds.rod_force_limit
        assert p.max_drive_torque <= bounds.drive_torque_limit
        assert p.max_irregularity <= bounds.irregularity_limit
    # The limits hold at the synthesis's settings too (computed without the fast model),
    # for the chosen design and the front's ends.
    for index in {0, front.chosen, len(front.points) - 1}:
        p = front.points[index]
        _, torque, force = peaks_at_table_settings(p.design, i4, SPEEDS, LOADS)
        assert torque == pytest.approx(p.max_drive_torque, rel=5e-3)
        assert force == pytest.approx(p.max_rod_force, rel=5e-3)
        assert force <= bounds.rod_force_limit * 1.005
        assert torque <= bounds.drive_torque_limit * 1.005


def test_the_front_keeps_the_irregularity_limit_in_the_time_domain(front):
    # The lightest design and the chosen one at the map's low speeds at full load (where the
    # irregularity is largest): periodic, and within the limit to the estimate's tolerance.
    # (Below the map the lightest sit on the stability's edge, where the time domain's
    # unstable band begins some 25 rpm off the linear one's.)
    limit = SizingBounds().irregularity_limit
    for index in {0, front.chosen}:
        design = front.points[index].design
        for speed_rpm in SPEEDS[:2]:
            fast = fast_point(design, speed_rpm, 1.0)
            measured, periodic = time_domain(design, speed_rpm, 1.0, fast.eccentricity[0, 0],
                                             fast.phase[0, 0])
            assert periodic and measured < 1.2 * fast.irregularity[0, 0]
            assert measured <= limit / 0.85
            assert fast.irregularity[0, 0] <= front.points[index].max_irregularity


def test_the_front_is_non_dominated_and_sorted(front):
    points = front.points
    assert len(points) >= 5
    for a in points:
        for b in points:
            dominates = (b.residual <= a.residual and b.added_inertia <= a.added_inertia
                         and (b.residual < a.residual or b.added_inertia < a.added_inertia))
            assert not dominates
    inertia = [p.added_inertia for p in points]
    assert inertia == sorted(inertia)


def test_the_chosen_design_beats_the_built_in_one(front):
    # Measured (seed 3, this map): chosen 17.7 N m at 0.092 kg m^2 (irregularity 0.087)
    # against the built-in design's 62.7 N m at 0.106 kg m^2 (0.179); the engine alone
    # leaves 371 N m.
    chosen, baseline = front.points[front.chosen], front.baseline
    assert baseline is not None and baseline.feasible
    assert chosen.residual <= baseline.residual
    assert chosen.added_inertia <= baseline.added_inertia
    # The rule: the least inertia within 5 % of the engine's main order above the best.
    best = min(p.residual for p in front.points)
    assert chosen.residual <= best + 0.05 * front.engine_residual
    assert all(p.residual > best + 0.05 * front.engine_residual
               for p in front.points[:front.chosen])


def test_the_front_is_reproducible_with_a_seed_and_on_two_processes(i4):
    calls = []
    runs = [size_kdf(i4, I3_DESIGN, SMALL_MAP, workers=w, seed=s, population=8, generations=3,
                     progress=(lambda done, total: calls.append((done, total))) if w == 2
                     else None)
            for w, s in ((1, 5), (2, 5), (1, 6))]
    assert front_rows(runs[0]) == front_rows(runs[1])
    assert front_rows(runs[0]) != front_rows(runs[2])
    assert calls[-1] == (24, 24) and np.all(np.diff([done for done, _ in calls]) >= 0)
    # I3_DESIGN is for another main order: no baseline, but its masses and name are used.
    assert runs[0].baseline is None
    assert all(p.design.engine == 'i3_1l0_turbo' for p in runs[0].points)


def test_limits_no_design_keeps_give_the_least_violating_one(i4):
    front = size_kdf(i4, I4_DESIGN, SMALL_MAP, SizingBounds(rod_force_limit=10.0), workers=1,
                     population=8, generations=2)
    assert len(front.points) == 1 and front.chosen == 0
    p = front.points[0]
    assert not p.feasible and p.max_rod_force > 10.0
    check_assembly(p.design.geometry, p.design.eccentricity_max)
    assert not front.baseline.feasible


def test_rows_and_plots(front, i4, tmp_path):
    rows = front_rows(front)
    assert [r['role'] for r in rows].count('chosen') == 1 and rows[-1]['role'] == 'baseline'
    assert len(rows) == len(front.points) + 1
    chosen = rows[front.chosen]
    design = front.points[front.chosen].design
    assert chosen['flywheel'] == design.masses.flywheel
    assert chosen['r_cg'] == design.geometry.r_cg and chosen['residual'] > 0
    # The rows hold the design whole: it is made again from them.
    names = ('r_cg', 'r_pg', 'crank_radius', 'rod_length', 'branch')
    remade = Design(chosen['engine'], replace(design.geometry, **{n: chosen[n] for n in names}),
                    replace(design.masses, **{n: chosen[n] for n in Masses.__dataclass_fields__}),
                    chosen['eccentricity_max'])
    assert remade == design
    front_plot(front, tmp_path / 'front.png')
    engine, residual = map_residuals(i4, design, SMALL_MAP)
    assert np.all(residual <= engine * (1 + 1e-9))
    compensated_map_plot(engine, residual, SPEEDS, LOADS, tmp_path / 'map.png')
    for name in ('front.png', 'map.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
