"""The paper's Fig. 6: main-order vibration over speed at steady state for the KDF (fixed
eccentricity and scheduled by the lookup table), the DMF, the single mass flywheel and the
DMF with centrifugal pendulums on its secondary,
and the crankshaft check of ``mendes2008_6cyl`` (vibratory shaft torques over speed)."""
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from kdf_sim.common.batch import run_jobs
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics.drivetrain import build_crankshaft_chain, build_drivetrain
from kdf_sim.dynamics.modes import linear_modes
from kdf_sim.dynamics.steady import steady_state
from kdf_sim.models.designs import builtin_design
from kdf_sim.models.engines import builtin_engine

DEVICES = ('kdf_fixed', 'kdf_scheduled', 'dmf', 'smf', 'dmf_cpva')
CHAIN_STEP = 2e-5  # s: the crankshaft chain's modes reach 3 kHz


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


def _device_row(job):
    engine_name, design, lookup, device, load, speeds = job
    engine = builtin_engine(engine_name)
    if device in ('kdf_fixed', 'kdf_scheduled'):
        model = build_drivetrain(engine, 'kdf', design)
    else:
        model = build_drivetrain(engine, device, design)
    crank, gearbox, settings, converged = [], [], [], True
    phase = fixed_phase(lookup, load)
    for n in speeds:
        if device == 'kdf_fixed':
            e, beta = design.eccentricity_max, phase
        elif device == 'kdf_scheduled':
            e, beta = lookup.at(n, load)
        else:
            e, beta = 0.0, 0.0
        state = steady_state(model, n * RPM, load, engine.main_order, eccentricity=e, phase=beta)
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


def sweep(engine_name: str, speeds: Sequence[float], loads: Sequence[float], lookup: Schedule,
          devices: Sequence[str] = DEVICES, workers: int = 2,
          progress: Callable[[int, int], None] | None = None) -> dict:
    """The Fig. 6 curves as the JSON form of ``kdf sweep``, over ``speeds`` (rpm) at each of
    ``loads``; ``lookup`` schedules the KDF and gives the fixed KDF its phase."""
    for device in devices:
        if device not in DEVICES:
            raise InputError('device', f'{device!r} is not one of {", ".join(DEVICES)} '
                                       '(or none for mendes2008_6cyl)')
    design = builtin_design(engine_name)
    jobs = [(engine_name, design, lookup, device, float(load), list(speeds))
            for load in loads for device in devices]
    rows = run_jobs(_device_row, jobs, workers, progress)
    result = {'engine': engine_name, 'order': builtin_engine(engine_name).main_order, 'loads': []}
    for load in loads:
        mine = [r for (job, r) in zip(jobs, rows, strict=True) if job[4] == float(load)]
        entry = {'load': float(load), 'devices': mine}
        fixed = [r for r in mine if r['device'] == 'kdf_fixed']
        entry['full_compensation_speed_rpm'] = (
            full_compensation_speed(fixed[0]['speed_rpm'], fixed[0]['crank_main_order_rpm'])
            if fixed else None)
        result['loads'].append(entry)
    return result


def _chain_point(job):
    engine_name, speed_rpm, load = job
    engine = builtin_engine(engine_name)
    model = build_crankshaft_chain(engine, speed_rpm * RPM)
    state = steady_state(model, speed_rpm * RPM, load, engine.main_order, max_step=CHAIN_STEP,
                         max_cycles=300)
    return state.vibratory_torque, state.main_order_speed_rpm['flywheel'], state.converged


def chain_sweep(engine_name: str, speeds: Sequence[float], load: float, workers: int = 2,
                progress: Callable[[int, int], None] | None = None) -> dict:
    """``kdf sweep --device none``: vibratory torque of every shaft of the crankshaft chain
    over ``speeds`` (rpm)."""
    if engine_name != 'mendes2008_6cyl':
        raise InputError('engine', '--device none is the crankshaft check of mendes2008_6cyl, '
                                   f'not {engine_name}')
    jobs = [(engine_name, float(n), float(load)) for n in speeds]
    points = run_jobs(_chain_point, jobs, workers, progress)
    names = list(points[0][0])
    frequencies, _ = linear_modes(build_crankshaft_chain(builtin_engine(engine_name), 1000 * RPM))
    return {
        'engine': engine_name, 'load': float(load), 'device': 'none',
        'shafts': [{'name': name, 'speed_rpm': list(map(float, speeds)),
                    'vibratory_torque_nm': [p[0][name] for p in points]} for name in names],
        'flywheel_main_order_rpm': [p[1] for p in points],
        'converged': all(p[2] for p in points),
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
