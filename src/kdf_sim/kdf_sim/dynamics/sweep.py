"""The paper's Fig. 6: main-order vibration over speed at steady state for the KDF (fixed
eccentricity and scheduled by the lookup table), the DMF, the single mass flywheel and the
DMF with centrifugal pendulums on its secondary,
and the vibratory shaft torques of a crankshaft of several inertias over speed (the check of
``mendes2008_6cyl`` against its published data)."""
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from kdf_sim.common.batch import run_jobs
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, in_range, positive
from kdf_sim.dynamics.drivetrain import Driveline, build_crankshaft_chain, build_drivetrain
from kdf_sim.dynamics.modes import linear_modes
from kdf_sim.dynamics.periodic import HARMONICS, PeriodicSolver
from kdf_sim.dynamics.steady import MAX_STEP, steady_state
from kdf_sim.models.crankshaft import Crankshaft
from kdf_sim.models.designs import Design, builtin_design
from kdf_sim.models.engine import SliderCrankEngine
from kdf_sim.models.engines import builtin_engine

if TYPE_CHECKING:
    from kdf_sim.dynamics.assembly import Model

DEVICES = ('kdf_fixed', 'kdf_scheduled', 'dmf', 'smf', 'dmf_cpva')


class Schedule(Protocol):
    """What the sweep needs of a lookup table (``kdf_control``'s ``Lookup``, which this package
    cannot import): its speed axis (rpm), the setting at an operating point and the speed of
    full compensation."""

    speed_rpm: np.ndarray

    def at(self, speed_rpm: float, load: float) -> tuple[float, float]:
        """(eccentricity in m, phase in rad) at ``speed_rpm`` (rpm) and ``load``."""

    def full_compensation_speed(self, load: float) -> float | None:
        """The lowest speed (rpm) of full compensation at ``load``; None if there is none."""


def fixed_phase(lookup: Schedule, load: float) -> float:
    """The phase of the fixed-eccentricity KDF: the table's phase at full compensation
    (where the table's eccentricity first drops below e_max at this load)."""
    speed = lookup.full_compensation_speed(load)
    return lookup.at(lookup.speed_rpm[-1] if speed is None else speed, load)[1]


@dataclass(frozen=True)
class Powertrain:
    """What a sweep models (it pickles, for the worker processes): the engine, its KDF
    design, the parts around the engine for each device (None: ``Driveline()``'s) and a
    crankshaft chain (None: rigid)."""
    name: str
    engine: SliderCrankEngine
    design: Design
    drivelines: dict[str, Driveline] | None = None
    crankshaft: Crankshaft | None = None

    @classmethod
    def builtin(cls, name: str) -> 'Powertrain':
        """The built-in engine ``name`` with its design."""
        return cls(name, builtin_engine(name), builtin_design(name))

    def model(self, device: str) -> 'Model':
        """The drivetrain with ``device`` (smf, dmf, dmf_cpva or kdf) on a dyno."""
        driveline = None if self.drivelines is None else self.drivelines[device]
        return build_drivetrain(self.engine, device, self.design, driveline,
                                crankshaft=self.crankshaft)


def _device_row(job):
    powertrain, lookup, device, load, speeds = job
    engine, design = powertrain.engine, powertrain.design
    model = powertrain.model('kdf' if device in ('kdf_fixed', 'kdf_scheduled') else device)
    # A crankshaft chain has modes of kHz: steps that resolve the highest (10 a period).
    highest = float(max(linear_modes(model)[0], default=0.0))
    max_step = min(MAX_STEP, 0.1 / highest) if highest > 0 else MAX_STEP
    crank, gearbox, settings, converged = [], [], [], True
    phase = fixed_phase(lookup, load)
    for n in speeds:
        if device == 'kdf_fixed':
            e, beta = design.eccentricity_max, phase
        elif device == 'kdf_scheduled':
            e, beta = lookup.at(n, load)
        else:
            e, beta = 0.0, 0.0
        state = steady_state(model, n * RPM, load, engine.main_order, eccentricity=e, phase=beta,
                             max_step=max_step)
        crank.append(state.main_order_speed_rpm['crankshaft'])
        gearbox.append(state.main_order_speed_rpm['gearbox_input'])
        settings.append((e, beta))
        converged = converged and state.converged
    return {'device': device, 'speed_rpm': list(map(float, speeds)),
            'crank_main_order_rpm': crank, 'gearbox_main_order_rpm': gearbox,
            'eccentricity': [s[0] for s in settings], 'phase': [s[1] for s in settings],
            'converged': converged,
            # Linearised at each speed: a pendulum's mode follows its order.
            'eigenfrequencies_hz': [linear_modes(model, speed=n * RPM)[0].tolist()
                                    for n in speeds]}


def full_compensation_speed(speeds: Sequence[float], amplitudes: Sequence[float]) -> float:
    """Speed of the least amplitude of the fixed-eccentricity KDF (rpm), refined by a
    parabola through the least sample and its neighbours."""
    a = np.asarray(amplitudes)
    i = int(np.argmin(a))
    if 0 < i < a.size - 1:
        x, y = np.asarray(speeds[i - 1:i + 2], dtype=float), a[i - 1:i + 2]
        p = np.polyfit(x, y, 2)
        if p[0] > 0:
            return float(min(max(-p[1] / (2 * p[0]), x[0]), x[-1]))
    return float(speeds[i])


def sweep(powertrain: Powertrain, speeds: Sequence[float], loads: Sequence[float],
          lookup: Schedule, devices: Sequence[str] = DEVICES, workers: int = 2,
          progress: Callable[[int, int], None] | None = None) -> dict:
    """The Fig. 6 curves as the JSON form of ``kdf sweep``, over ``speeds`` (rpm) at each of
    ``loads``; ``lookup`` schedules the KDF and gives the fixed KDF its phase."""
    for device in devices:
        if device not in DEVICES:
            raise InputError('device', f'{device!r} is not one of {", ".join(DEVICES)} '
                                       '(or none for mendes2008_6cyl)')
    jobs = [(powertrain, lookup, device, float(load), list(speeds))
            for load in loads for device in devices]
    rows = run_jobs(_device_row, jobs, workers, progress)
    result = {'engine': powertrain.name, 'order': powertrain.engine.main_order, 'loads': []}
    for load in loads:
        mine = [r for (job, r) in zip(jobs, rows, strict=True) if job[3] == float(load)]
        entry = {'load': float(load), 'devices': mine}
        fixed = [r for r in mine if r['device'] == 'kdf_fixed']
        entry['full_compensation_speed_rpm'] = (
            full_compensation_speed(fixed[0]['speed_rpm'], fixed[0]['crank_main_order_rpm'])
            if fixed else None)
        result['loads'].append(entry)
    return result


# How a loss factor of the shafts is evaluated: at each harmonic's frequency (published
# practice; the harmonic balance alone can) or frozen at the main order's.
DAMPING = ('loss-factor-per-harmonic', 'frozen')
METHODS = ('harmonic', 'time')


def _chain_time_point(job):
    engine, crankshaft, speed_rpm, load, max_order = job
    model = build_crankshaft_chain(engine, crankshaft, speed_rpm * RPM)
    # RK4 steps of 0.06 periods of the highest mode (2e-5 s for mendes2008_6cyl's 3 kHz).
    step = min(MAX_STEP, 0.06 * 2 * np.pi / crankshaft.natural_frequencies()[-1])
    state = steady_state(model, speed_rpm * RPM, load, engine.main_order, max_step=step,
                         max_cycles=400, tolerance=1e-6, max_order=max_order)
    return {'vibratory': {name: float(np.sum(a)) for name, a in state.torque_orders.items()},
            'half': state.vibratory_torque, 'converged': state.converged,
            'flywheel': state.main_order_speed_rpm[crankshaft.names[-1]]}


class ChainPoints:
    """The steady states of ``crankshaft`` with ``engine``'s cylinders on its throws, at
    speeds asked in batches: by harmonic balance (``method='harmonic'``, with ``harmonics``
    harmonics of the cycle) or by integrating cycles (``'time'``, in ``workers`` processes); a
    loss factor evaluated as ``damping`` says (the time domain can only freeze it)."""

    def __init__(self, engine: SliderCrankEngine, crankshaft: Crankshaft, load: float,
                 method: str = 'harmonic', damping: str = DAMPING[0], max_order: float = 12.0,
                 harmonics: int = HARMONICS, workers: int = 2,
                 progress: Callable[[int, int], None] | None = None):
        if method not in METHODS:
            raise InputError('method', f'{method!r} is not one of {", ".join(METHODS)}')
        if damping not in DAMPING:
            raise InputError('damping', f'{damping!r} is not one of {", ".join(DAMPING)}')
        if method == 'time' and damping == DAMPING[0] and crankshaft.loss_factor is not None:
            raise InputError('damping', 'the time domain cannot evaluate a loss factor at each '
                                        'harmonic: use frozen (at the main order)')
        self.engine, self.crankshaft = engine, crankshaft
        self.load = in_range('load', load, 0.0, 1.0)
        self.max_order = in_range('max_order', max_order, 0.5, (harmonics - 1) / 2)
        self.method, self.harmonics = method, harmonics
        self.workers, self.progress = workers, progress
        self.per_harmonic = damping == DAMPING[0] and crankshaft.loss_factor is not None
        # A loss factor frozen at the main order differs with the speed: a model each.
        self.frozen = damping != DAMPING[0] and crankshaft.loss_factor is not None
        self.model = build_crankshaft_chain(engine, crankshaft, 1000 * RPM)  # checks it all

    def __call__(self, speeds_rpm: Sequence[float]) -> list[dict]:
        """Per speed (rpm): each shaft's sum of order amplitudes (``vibratory``) and half
        peak-to-peak torque (``half``, N m), the flywheel's main-order speed amplitude (rpm),
        and whether the solution converged."""
        if self.method == 'time':
            jobs = [(self.engine, self.crankshaft, float(n), self.load, self.max_order)
                    for n in speeds_rpm]
            return run_jobs(_chain_time_point, jobs, self.workers, self.progress)
        points, state = [], None
        eta = (np.full(len(self.crankshaft.stiffnesses), self.crankshaft.loss_factor)
               if self.per_harmonic else None)
        solver = PeriodicSolver(self.model, eta, self.harmonics)
        for i, n in enumerate(speeds_rpm):
            if self.frozen:
                solver = PeriodicSolver(build_crankshaft_chain(
                    self.engine, self.crankshaft, n * RPM), None, self.harmonics)
            state = solver.solve(n * RPM, self.load, start=state)
            points.append({'vibratory': state.sum_of_orders(self.max_order),
                           'half': state.half_peak_to_peak(), 'converged': state.converged,
                           'flywheel': state.speed_amplitude(
                               self.crankshaft.names[-1], self.engine.main_order) / RPM})
            if self.progress:
                self.progress(i + 1, len(speeds_rpm))
        return points


def refine_peaks(points: dict[float, dict], evaluate: Callable[[list[float]], list[dict]],
                 tolerance_rpm: float, share: float = 0.5) -> None:
    """Adds speeds to ``points`` (speed in rpm -> point) around each shaft's local maxima of
    its vibratory torque that reach ``share`` of its largest, until both neighbours of each
    are within ``tolerance_rpm``: the peak lies between them."""
    for _ in range(30):
        speeds = sorted(points)
        wanted = set()
        for name in points[speeds[0]]['vibratory']:
            values = np.array([points[n]['vibratory'][name] for n in speeds])
            for i in range(1, len(speeds) - 1):
                if values[i - 1] <= values[i] >= values[i + 1] \
                        and values[i] >= share * values.max():
                    wanted.update(0.5 * (speeds[i] + speeds[k]) for k in (i - 1, i + 1)
                                  if abs(speeds[k] - speeds[i]) > tolerance_rpm)
        if not wanted:
            return
        wanted = sorted(wanted)
        points.update(zip(wanted, evaluate(wanted), strict=True))


def chain_sweep(engine: SliderCrankEngine, crankshaft: Crankshaft, speeds_rpm: Sequence[float],
                load: float, workers: int = 2, progress: Callable[[int, int], None] | None = None,
                method: str = 'harmonic', damping: str = DAMPING[0], max_order: float = 12.0,
                harmonics: int = HARMONICS, peak_tolerance_rpm: float | None = 5.0) -> dict:
    """``kdf sweep --device none``: the vibratory torque of every shaft of ``crankshaft`` over
    ``speeds_rpm``, as published data give it (the sum of the amplitudes of its orders 0.5 ..
    ``max_order``, N m) and as half the peak-to-peak torque over the cycle; the grid refined
    around each resonance peak to ``peak_tolerance_rpm`` (None: not refined); its top-level
    ``peak_speed_rpm`` is the last shaft's (to the flywheel). ``method``, ``damping``,
    ``harmonics``: as ``ChainPoints`` takes them."""
    evaluate = ChainPoints(engine, crankshaft, load, method, damping, max_order, harmonics,
                           workers, progress)
    if not speeds_rpm:
        raise InputError('speeds_rpm', 'needs at least one speed')
    grid = [in_range(f'speeds_rpm[{i}]', n, 0.0, 20000.0, 'rpm', low_open=True)
            for i, n in enumerate(speeds_rpm)]
    if peak_tolerance_rpm is not None:
        positive('peak_tolerance_rpm', peak_tolerance_rpm, 'rpm')
    points = dict(zip(grid, evaluate(grid), strict=True))
    if peak_tolerance_rpm is not None:
        refine_peaks(points, evaluate, peak_tolerance_rpm)
    speeds = sorted(points)
    frequencies, _ = linear_modes(evaluate.model)
    shafts = []
    for name in crankshaft.shaft_names():
        values = [points[n]['vibratory'][name] for n in speeds]
        # The peak: the least of the negated values, refined by the same parabola.
        shafts.append({'name': name, 'speed_rpm': speeds, 'vibratory_torque_nm': values,
                       'half_peak_to_peak_nm': [points[n]['half'][name] for n in speeds],
                       'peak_speed_rpm': full_compensation_speed(speeds, [-v for v in values]),
                       'peak_torque_nm': max(values)})
    return {
        'engine': engine.name, 'load': float(load), 'device': 'none', 'method': method,
        'damping': damping if crankshaft.loss_factor is not None else 'viscous',
        'inertias': 'mean-included' if crankshaft.inertias_include_masses else 'added',
        'max_order': max_order, 'grid_speed_rpm': grid, 'shafts': shafts,
        'peak_speed_rpm': shafts[-1]['peak_speed_rpm'],
        'flywheel_main_order_rpm': [points[n]['flywheel'] for n in speeds],
        'converged': all(points[n]['converged'] for n in speeds),
        'eigenfrequencies_hz': frequencies.tolist(),
    }


def campbell_modes(result: dict) -> list[tuple[str, list[float], list[list[float]]]]:
    """(label, speeds, eigenfrequencies per speed) of each model of a sweep result, for
    campbell_plot (the scheduled KDF is the same model as the fixed one)."""
    if result.get('device') == 'none':
        speeds = result['shafts'][0]['speed_rpm']
        frequencies = [result['eigenfrequencies_hz']] * len(speeds)
        return [(f"{result['engine']} crankshaft", speeds, frequencies)]
    devices = {d['device']: d for entry in result['loads'] for d in entry['devices']}
    return [(name, d['speed_rpm'], d['eigenfrequencies_hz']) for name, d in devices.items()
            if name != 'kdf_scheduled']


def rpm_grid(start: float, stop: float, count: int) -> list[float]:
    """``count`` speeds (rpm) evenly from ``start`` to ``stop``."""
    return [float(x) for x in np.linspace(start, stop, count)]


def shape_checks(result: dict) -> list[dict[str, float]]:
    """The paper's facts about Fig. 6, as checked quantities: for each load the minimum
    of the fixed-e KDF relative to its value at the lowest speed, its rise after the
    minimum, and the scheduled KDF's largest value above the minimum relative to the SMF."""
    checks = []
    for entry in result['loads']:
        by = {d['device']: d for d in entry['devices']}
        if 'kdf_fixed' not in by:
            continue
        fixed = np.array(by['kdf_fixed']['crank_main_order_rpm'])
        speeds = np.array(by['kdf_fixed']['speed_rpm'])
        i = int(np.argmin(fixed))
        check = {'load': entry['load'], 'minimum_speed_rpm': float(speeds[i]),
                 'minimum_over_start': float(fixed[i] / fixed[0]),
                 'end_over_minimum': float(fixed[-1] / fixed[i])}
        if 'kdf_scheduled' in by and 'smf' in by:
            above = speeds >= speeds[i]
            scheduled = np.array(by['kdf_scheduled']['crank_main_order_rpm'])[above]
            smf = np.array(by['smf']['crank_main_order_rpm'])[above]
            check['scheduled_over_smf_max'] = float(np.max(scheduled / smf))
        checks.append(check)
    return checks
