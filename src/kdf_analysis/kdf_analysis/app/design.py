"""The design commands of ``kdf``: ``transfer``, ``synth`` and ``table`` (pure logic; no rclpy)."""
import json
from pathlib import Path

import numpy as np

from kdf_control.scheduling.synthesis import (
    DESIGN_PARAMETERS,
    mechanism_torque,
    period_angles,
    synthesise,
)
from kdf_control.scheduling.table import build_table, write_table
from kdf_sim.common.config import check_sections, load_config, section
from kdf_sim.common.progress import Progress
from kdf_sim.common.units import CYCLE, RPM
from kdf_sim.common.validation import InputError, in_range
from kdf_sim.models.designs import builtin_design
from kdf_sim.models.engine import HarmonicTorque
from kdf_sim.models.engines import builtin_engine
from kdf_sim.models.transfer import ideal_transfer


def demand_source(spec, where):
    """The demanded torque of a config section: ``torque`` (harmonics) or ``engine`` with
    ``load``, at ``speed_rpm``. Returns (torque(phi) -> N m, its period in rad, speed rad/s,
    description)."""
    speed_rpm = in_range(f'{where}.speed_rpm', spec['speed_rpm'], 0.0, 20000.0, 'rpm', low_open=True)
    speed = speed_rpm * RPM
    if ('torque' in spec) == ('engine' in spec):
        raise InputError(where, 'give either torque (harmonics) or engine (with load), not both or neither')
    if 'torque' in spec:
        if 'load' in spec:
            raise InputError(f'{where}.load', 'applies to an engine, not to torque harmonics')
        harmonics = HarmonicTorque.from_config(spec['torque'], f'{where}.torque')
        return harmonics.torque, harmonics.period, speed, 'harmonics'
    try:
        engine = builtin_engine(spec['engine'])
    except InputError as error:
        raise error.within('engine', f'{where}.engine') from None
    load = in_range(f'{where}.load', spec.get('load', 1.0), 0.0, 1.0)
    return (lambda phi: engine.torque(phi, speed, load)), CYCLE / engine.cylinders, speed, engine.name


def transfer(args):
    config = load_config(args.config)
    check_sections(config, {'transfer'})
    spec = section(config, 'transfer', {'inertia', 'speed_rpm', 'period', 'torque', 'engine', 'load', 'points'},
                   required=('inertia', 'speed_rpm'))
    torque, own_period, speed, source = demand_source(spec, 'transfer')
    try:
        t = ideal_transfer(torque, spec['inertia'], speed, spec.get('period', own_period), spec.get('points', 10001))
    except InputError as error:
        raise error.within('', 'transfer') from None
    result = {
        'feasible': t.feasible,
        'C1': t.c1 if t.feasible else None,
        'psi_minus_phi_pp_rad': t.psi_minus_phi_pp if t.feasible else None,
        'relative_acceleration_max_rad_s2': t.relative_acceleration_max if t.feasible else None,
        'dpsi_min': float(t.dpsi.min()) if t.feasible else None,
        'dpsi_max': float(t.dpsi.max()) if t.feasible else None,
        'period_rad': t.period,
        'speed_rpm': speed / RPM,
        'inertia_kg_m2': t.inertia,
        'torque_source': source,
        'mean_removed_nm': t.mean_removed,
        'min_feasible_speed_rpm': t.min_feasible_speed / RPM,
        'min_feasible_inertia_kg_m2': t.min_feasible_inertia,
        'points': int(t.phi.size),
    }
    if args.plot:
        from kdf_analysis.plots import transfer_plot
        transfer_plot(t, args.plot)
        result['plot'] = args.plot
    emit(result, args.json)
    return 0


def design_from(spec, where, default):
    """A built-in design (``design``: its engine name) with ``overrides`` of its parameters."""
    name = spec.get('design', default)
    try:
        design = builtin_design(name)
    except InputError as error:
        raise error.within('engine', f'{where}.design') from None
    overrides = spec.get('overrides', {})
    if not isinstance(overrides, dict):
        raise InputError(f'{where}.overrides', 'must be a mapping of parameter: value')
    try:
        return design.with_parameters(**overrides)
    except InputError as error:
        raise error.within('', f'{where}.overrides') from None
    except TypeError:
        raise InputError(f'{where}.overrides', 'values must be numbers') from None


def synth(args):
    config = load_config(args.config)
    check_sections(config, {'synth'})
    spec = section(config, 'synth', {'speed_rpm', 'torque', 'engine', 'load', 'design', 'overrides', 'free',
                                     'points'}, required=('speed_rpm',))
    torque, _, speed, source = demand_source(spec, 'synth')
    design = design_from(spec, 'synth', spec.get('engine', 'i3_1l0_turbo'))
    free = spec.get('free', {})
    if not isinstance(free, dict):
        raise InputError('synth.free', f'must map parameter names ({", ".join(DESIGN_PARAMETERS)}) to [low, high]')
    bounds = {}
    for name, value in free.items():
        if not (isinstance(value, list) and len(value) == 2):
            raise InputError(f'synth.free.{name}', 'must be [low, high]')
        bounds[name] = (value[0], value[1])
    points = int(in_range('synth.points', spec.get('points', 720), 16, 10 ** 6))
    phi = period_angles(design, points)
    values = np.asarray(torque(phi), dtype=float)
    demand = values - values.mean()
    try:
        result = synthesise(design, phi, demand, speed, bounds)
    except InputError as error:
        raise error.within('', 'synth') from None
    out = {
        'values': result.values,
        'residual_rms_nm': result.residual_rms,
        'relative_residual': result.relative_residual,
        'main_order_residual': result.main_order_residual,
        'objective_nm2': result.objective,
        'active_bounds': result.active_bounds,
        'success': result.success,
        'evaluations': result.evaluations,
        'speed_rpm': speed / RPM,
        'torque_source': source,
        'design': design.engine,
        'eccentricity_max': design.eccentricity_max,
    }
    if args.plot:
        from kdf_analysis.plots import synthesis_plot
        fitted = design.with_parameters(**{k: v for k, v in result.values.items() if k in bounds})
        made = mechanism_torque(fitted, result.values['eccentricity'], result.values['phase'], phi, speed)
        synthesis_plot(phi, demand, made, f'synthesis for {source} at {speed / RPM:.0f} rpm: '
                                          f'main order left {100 * result.main_order_residual:.1f} %', args.plot)
        out['plot'] = args.plot
    emit(out, args.json)
    return 0


def axis(spec, field, default):
    """An axis: a list of values, or {start, stop, count}."""
    value = spec.get(field, default)
    if isinstance(value, dict):
        extra = set(value) - {'start', 'stop', 'count'}
        if extra or len(value) != 3:
            raise InputError(f'table.{field}', 'must be a list of values or {start, stop, count}')
        count = int(in_range(f'table.{field}.count', value['count'], 2, 10000))
        return np.linspace(value['start'], value['stop'], count)
    if not isinstance(value, list):
        raise InputError(f'table.{field}', 'must be a list of values or {start, stop, count}')
    return np.asarray(value, dtype=float)


def table(args):
    config = load_config(args.config) if args.config else {}
    check_sections(config, {'table'})
    spec = section(config, 'table', {'design', 'overrides', 'speed_rpm', 'load', 'points', 'workers'})
    if args.design:
        spec = {**spec, 'design': args.design}
    design = design_from(spec, 'table', 'i3_1l0_turbo')
    speeds = axis(spec, 'speed_rpm', {'start': 600.0, 'stop': 4000.0, 'count': 30})
    loads = axis(spec, 'load', {'start': 0.0, 'stop': 1.0, 'count': 11})
    workers = int(in_range('workers', args.workers or spec.get('workers', 2), 1, 64))
    points = int(in_range('table.points', spec.get('points', 360), 16, 10 ** 5))
    bar = Progress('kdf table', len(speeds), 'speeds', enabled=not args.no_progress)
    try:
        result = build_table(design, speeds, loads, points, workers, progress=bar.update)
    except InputError as error:
        raise error.within('', 'table') from None
    bar.close()
    write_table(result, args.output)
    plot = args.plot or str(Path(args.output).with_suffix('.png'))
    from kdf_analysis.plots import table_plot
    table_plot(result, plot)
    unsaturated = ~result.saturated
    emit({
        'output': args.output,
        'plot': plot,
        'design': design.engine,
        'speeds': int(len(speeds)),
        'loads': int(len(loads)),
        'eccentricity_max': design.eccentricity_max,
        'saturated_points': int(result.saturated.sum()),
        'main_order_residual_max_unsaturated': float(result.main_order_residual[unsaturated].max())
        if unsaturated.any() else None,
    }, args.json)
    return 0


def emit(result, as_json):
    if as_json:
        print(json.dumps(result))
        return
    for key, value in result.items():
        if isinstance(value, dict):
            value = ', '.join(f'{k}={v:.6g}' if isinstance(v, float) else f'{k}={v}' for k, v in value.items()) or '-'
        elif isinstance(value, float):
            value = f'{value:.7g}'
        print(f'{key:36} {value}')


def sweep_command(args):
    from kdf_analysis.plots import campbell_plot, chain_plot, sweep_plot
    from kdf_control.scheduling.lookup import Lookup
    from kdf_control.scheduling.table import design_lookup
    from kdf_sim.dynamics import sweep
    from kdf_sim.models.engines import builtin_engine
    devices = args.device or list(sweep.DEVICES)
    loads = args.load or ([1.0] if devices == ['none'] else [1.0, 0.5])
    for i, load in enumerate(loads):
        in_range(f'--load[{i}]', load, 0.0, 1.0)
    workers = int(in_range('--workers', args.workers, 1, 64))
    if devices == ['none']:
        start, stop, count = args.speed_rpm or (1000.0, 2550.0, 16)
    else:
        if 'none' in devices:
            raise InputError('--device', 'none (the crankshaft check) runs alone')
        start, stop, count = args.speed_rpm or (800.0, 4000.0, 35)
    in_range('--speed-rpm START', start, 0.0, 20000.0, 'rpm', low_open=True)
    in_range('--speed-rpm STOP', stop, start, 20000.0, 'rpm', low_open=True)
    speeds = sweep.rpm_grid(start, stop, int(in_range('--speed-rpm COUNT', count, 2, 1000)))
    bar = Progress('kdf sweep', 1, 'runs', enabled=not args.no_progress)
    progress = bar.update
    if devices == ['none']:
        result = sweep.chain_sweep(args.engine, speeds, loads[0], workers, progress)
        chain_plot(result, args.plot)
    else:
        if args.table:
            lookup = Lookup.from_file(args.table)
        else:
            lookup = design_lookup(builtin_design(args.engine), speeds[0], speeds[-1], workers)
        result = sweep.sweep(args.engine, speeds, loads, lookup, devices, workers, progress)
        result['shape'] = sweep.shape_checks(result)
        sweep_plot(result, args.plot)
    bar.close()
    result['plot'] = args.plot
    order = builtin_engine(args.engine).main_order
    campbell_plot([], [], [], f'{args.engine}, linear modes of the models', '-', args.campbell,
                  line_orders=[order * m for m in (1, 2, 3, 4)], modes=sweep.campbell_modes(result))
    result['campbell'] = args.campbell
    if args.json:
        print(json.dumps(result))
    elif devices == ['none']:
        print(f"eigenfrequencies_hz {', '.join(f'{f:.0f}' for f in result['eigenfrequencies_hz'])}")
        for shaft in result['shafts']:
            print(f"{shaft['name']:15} max vibratory torque {max(shaft['vibratory_torque_nm']):8.0f} N m")
    else:
        for entry in result['loads']:
            print(f"load {entry['load']:.2f}: full compensation at {entry['full_compensation_speed_rpm']:.0f} rpm")
            for d in entry['devices']:
                print(f"  {d['device']:14} crankshaft {min(d['crank_main_order_rpm']):7.2f} .. "
                      f"{max(d['crank_main_order_rpm']):7.2f} rpm, gearbox input "
                      f"{min(d['gearbox_main_order_rpm']):7.2f} .. {max(d['gearbox_main_order_rpm']):7.2f} rpm")
        print(f"plot {args.plot}")
    if not args.json:
        print(f"campbell {args.campbell}")
    return 0
