"""``kdf design``: the KDF sized for an engine over its operating map.

The mechanism (flywheel inertia, output crank radius, rod length, planet radius with the
carrier radius ``r_cg = i r_pg`` at the engine's main order ``i``, eccentricity travel) is
chosen within ``SizingBounds`` for two objectives, as a Pareto front:

- the residual: the weighted RMS over the map of the main-order amplitude (N m, absolute)
  left at each point by the settings the lookup table's synthesis would choose there (the
  least squares of the drive torque against the demand, eq. 8);
- the added inertia: the mechanism's period-mean reduced inertia at the crankshaft
  (kg m^2), the largest over the travel.

Constraints: assembly over the whole travel, the travel within the planet radius and the
actuator's travel, the rod force, the drive torque and the crankshaft's cyclic irregularity
within their limits at the settings over the map, and the driveline's first mode stable
there and down to ``STABLE_BELOW`` of the map's lowest speed (``sizing_irregularity``: a
light crankshaft puts the mode where the main order pumps it, and the swing grows).

The optimiser is pymoo's NSGA-II (measured against scipy's differential evolution on an
epsilon-constraint sweep: a front of larger hypervolume in fewer evaluations); each
candidate is evaluated by the fast model of ``sizing_settings``.

The chosen point: the one of least added inertia whose residual is within ``CHOSEN_SHARE``
of the engine's own weighted RMS main order above the least residual on the front."""
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from kdf_control.scheduling.sizing_irregularity import (
    CRANK_INERTIA,
    DRIVELINE_DAMPING,
    DRIVELINE_STIFFNESS,
    CrankSide,
)
from kdf_control.scheduling.sizing_objectives import Evaluation, Problem, SizingBounds
from kdf_control.scheduling.sizing_settings import map_demand, on_map, response
from kdf_sim.common.batch import run_jobs
from kdf_sim.common.validation import InputError, integer
from kdf_sim.models.designs import Design
from kdf_sim.models.engine import SliderCrankEngine
from kdf_sim.models.mechanism import Geometry, Masses
from kdf_sim.models.operating_grid import check_axis

__all__ = ['Front', 'FrontPoint', 'OperatingMap', 'SizingBounds', 'front_rows', 'map_residuals',
           'size_kdf']

MAX_MAP_POINTS = 5000  # the map's points: each costs an engine evaluation and a fit per candidate
POPULATION = 100  # NSGA-II population and generations of ``kdf design`` (measured: README)
GENERATIONS = 100
CHOSEN_SHARE = 0.05  # of the engine's weighted RMS main order: -26 dB of it
# Fractions of the map's lowest speed where the first mode must be stable too: without them
# the lightest designs put its unstable band (10 to 15 % wide in speed at full load) just
# below the map, where the engine passes on its way to idle.
STABLE_BELOW = np.array([0.9, 0.925, 0.95, 0.975])
DEFAULT_BOUNDS = SizingBounds()  # frozen: one instance serves every call


@dataclass(frozen=True)
class OperatingMap:
    """Speeds (rpm, increasing, 1 .. 20000), loads (0 .. 1, increasing) and the weight of each
    point (speeds x loads: how long the engine spends there), normalised to sum 1; uniform
    when not given."""

    speed_rpm: np.ndarray
    load: np.ndarray
    weight: np.ndarray | None = None

    def __post_init__(self):
        speed = check_axis('design.map.speed_rpm', self.speed_rpm, 1.0, 20000.0, 'rpm', least=2)
        load = check_axis('design.map.load', self.load, 0.0, 1.0, least=2)
        shape = (speed.size, load.size)
        if speed.size * load.size > MAX_MAP_POINTS:
            raise InputError('design.map', f'{shape[0]} x {shape[1]} points; at most '
                                           f'{MAX_MAP_POINTS}')
        weight = np.ones(shape) if self.weight is None else self.weight
        try:
            weight = np.asarray(weight, dtype=float)
        except (TypeError, ValueError):
            raise InputError('design.map.weight', 'values must be numbers') from None
        if weight.shape != shape:
            raise InputError('design.map.weight', f'must be a grid of {shape[0]} x {shape[1]} '
                                                  f'(speeds x loads), got shape {weight.shape}')
        if not np.all(np.isfinite(weight)) or np.any(weight < 0) or not np.sum(weight) > 0:
            raise InputError('design.map.weight', 'values must be finite, >= 0 and not all 0')
        object.__setattr__(self, 'speed_rpm', speed)
        object.__setattr__(self, 'load', load)
        object.__setattr__(self, 'weight', weight / np.sum(weight))


@dataclass
class FrontPoint:
    """A design and its figures over the map: the weighted RMS main-order residual (N m), the
    added inertia (kg m^2), the largest rod force (N), drive torque (N m) and crankshaft
    irregularity ``(w_max - w_min) / w_mean`` (infinite: the driveline's first mode unstable
    at some point) at its settings, and whether it keeps every constraint."""

    design: Design
    residual: float
    added_inertia: float
    max_rod_force: float
    max_drive_torque: float
    feasible: bool
    max_irregularity: float


@dataclass
class Front:
    """The Pareto front, sorted by added inertia; ``chosen`` indexes the point the rule picks
    (module docstring); ``baseline`` the base design evaluated the same way (None if it is
    not made for the engine's main order); ``evaluations`` of candidates and wall
    ``seconds``; ``engine_residual``: the engine's own weighted RMS main order (N m), the
    residual without a KDF."""

    points: list[FrontPoint]
    chosen: int
    baseline: FrontPoint | None
    evaluations: int
    seconds: float
    engine_residual: float = 0.0


def size_kdf(engine: SliderCrankEngine, base: Design, operating_map: OperatingMap,
             bounds: SizingBounds = DEFAULT_BOUNDS, workers: int = 2, seed: int = 0,
             progress: Callable[[int, int], None] | None = None, *,
             population: int = POPULATION, generations: int = GENERATIONS,
             crank_inertia: float = CRANK_INERTIA,
             driveline_stiffness: float = DRIVELINE_STIFFNESS,
             driveline_damping: float = DRIVELINE_DAMPING) -> Front:
    """The front of KDF designs for ``engine`` over ``operating_map``: NSGA-II with
    ``population`` candidates over ``generations`` (reproducible with ``seed``), each
    generation evaluated on ``workers`` processes; ``progress(done, total)`` in candidate
    evaluations. The crankshaft carries ``crank_inertia`` (kg m^2) beside the mechanism and
    drives the load through ``driveline_stiffness`` (N m/rad) and ``driveline_damping``
    (N m s/rad); defaults: ``Driveline``'s crankshaft + KDF carrier, clutch damper in series
    with the driveline, the clutch damper's damping."""
    started = time.monotonic()
    workers = integer('workers', workers, 1, 256)
    seed = integer('seed', seed, 0, 2 ** 32 - 1)
    population = integer('design.population', population, 4, 10000)
    generations = integer('design.generations', generations, 1, 100000)
    ratio = float(engine.main_order)
    demand = map_demand(engine, operating_map.speed_rpm, operating_map.load,
                        operating_map.weight, ratio)
    crank = CrankSide(crank_inertia, driveline_stiffness, driveline_damping)
    below = map_demand(engine, operating_map.speed_rpm[0] * STABLE_BELOW, operating_map.load,
                       np.ones((STABLE_BELOW.size, operating_map.load.size)), ratio)
    problem = Problem(base=base, demand=demand, bounds=bounds, ratio=ratio, crank=crank,
                      below=below)
    x, evaluations = _optimise(problem, population, generations, workers, seed, progress)
    found = problem.evaluate(x)
    points = [_point(e) for e in _non_dominated(found)]
    baseline = None
    if math.isclose(base.geometry.ratio, ratio, rel_tol=1e-9):
        baseline = _point(problem.evaluate_designs([base])[0])
    return Front(points=points, chosen=_chosen(points, demand.rms), baseline=baseline,
                 evaluations=evaluations, seconds=time.monotonic() - started,
                 engine_residual=demand.rms)


def _optimise(problem, population, generations, workers, seed, progress):
    """The final population (unit-box candidates) of NSGA-II and the evaluations it made."""
    # pymoo is loaded only here: the CLI's other commands start without it.
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem as Vectorised
    from pymoo.optimize import minimize

    total = population * generations
    done = [0]

    class Sizing(Vectorised):
        def __init__(self):
            super().__init__(n_var=5, n_obj=2, n_ieq_constr=4, xl=0.0, xu=1.0)

        def _evaluate(self, x, out, *args, **kwargs):
            chunks = [(problem, part) for part in np.array_split(x, min(workers, len(x)))]
            rows = [row for part in run_jobs(_objectives, chunks, workers) for row in part]
            out['F'] = np.array([row[:2] for row in rows])
            out['G'] = np.array([row[2:] for row in rows])
            done[0] += len(x)
            if progress:
                progress(min(done[0], total), total)

    result = minimize(Sizing(), NSGA2(pop_size=population), ('n_gen', generations), seed=seed,
                      verbose=False)
    if progress:
        progress(total, total)
    return result.pop.get('X'), int(result.algorithm.evaluator.n_eval)


def _objectives(job):
    """Objectives and constraints of a chunk of candidates (in a worker)."""
    problem, x = job
    return [[e.residual, e.added_inertia, *e.violation] for e in problem.evaluate(x)]


def _non_dominated(evaluations):
    """The feasible evaluations no other dominates, by added inertia; if none is feasible,
    the one that violates its constraints least."""
    feasible = sorted((e for e in evaluations if e.feasible),
                      key=lambda e: (e.added_inertia, e.residual))
    if not feasible:
        built = [e for e in evaluations if e.design is not None]
        if not built:
            raise InputError('design.bounds', 'no candidate found assembles: widen the bounds '
                                              '(crank_radius, rod_length, r_pg)')
        return [min(built, key=lambda e: np.sum(np.maximum(e.violation, 0.0)))]
    front = []
    for e in feasible:  # sorted by inertia: kept if it has less residual than all before
        if not front or e.residual < front[-1].residual:
            front.append(e)
    return front


def _point(evaluation: Evaluation) -> FrontPoint:
    e = evaluation
    return FrontPoint(design=e.design, residual=e.residual, added_inertia=e.added_inertia,
                      max_rod_force=e.rod_force, max_drive_torque=e.drive_torque,
                      feasible=e.feasible, max_irregularity=e.irregularity)


def _chosen(points, engine_residual):
    threshold = min(p.residual for p in points) + CHOSEN_SHARE * engine_residual
    return next(i for i, p in enumerate(points) if p.residual <= threshold)


def front_rows(front: Front) -> list[dict]:
    """Rows for JSON or CSV: ``role`` (front, chosen, baseline), ``point`` (index on the
    front, None for the baseline), the design's parameters by name (SI: m, kg, kg m^2) and
    its figures (residual N m, added_inertia kg m^2, max_rod_force N, max_drive_torque N m,
    max_irregularity (dimensionless; infinite: unstable), feasible)."""
    rows = []
    labelled = [('chosen' if i == front.chosen else 'front', i, p)
                for i, p in enumerate(front.points)]
    if front.baseline is not None:
        labelled.append(('baseline', None, front.baseline))
    for role, index, p in labelled:
        d = p.design
        row = {'role': role, 'point': index, 'engine': d.engine}
        row.update({f.name: getattr(d.geometry, f.name) for f in fields(Geometry)})
        row.update({f.name: getattr(d.masses, f.name) for f in fields(Masses)})
        row.update(eccentricity_max=d.eccentricity_max, residual=p.residual,
                   added_inertia=p.added_inertia, max_rod_force=p.max_rod_force,
                   max_drive_torque=p.max_drive_torque,
                   max_irregularity=p.max_irregularity, feasible=p.feasible)
        rows.append(row)
    return rows


def map_residuals(engine: SliderCrankEngine, design: Design,
                  operating_map: OperatingMap) -> tuple[np.ndarray, np.ndarray]:
    """The engine's main-order amplitude and the residual main order with ``design`` at its
    settings (N m; grids of speeds x loads) over ``operating_map``."""
    demand = map_demand(engine, operating_map.speed_rpm, operating_map.load,
                        operating_map.weight, design.geometry.ratio)
    return demand.amplitude, on_map(response(design), demand).residual
