"""``kdf rig``, ``kdf estimate`` and ``kdf validate-rig``: the rig model, its recordings, the
fit of its parameters to a recording and the paper's Fig. 9 (pure; no rclpy)."""
import json
import signal
import time
from dataclasses import fields
from pathlib import Path

import numpy as np
import yaml

from kdf_analysis.rig.recording import JOINT_STATES, MEASUREMENTS, RigBagWriter, read_rig_bag
from kdf_sim.common.config import load_config, section
from kdf_sim.common.progress import Progress
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, in_range
from kdf_sim.rig import model as R

NUMERIC = [f.name for f in fields(R.RigParameters) if f.name != 'design']


def load_rig(path):
    """The rig of a parameter file's ``rig:`` section (the defaults for fields it leaves out)."""
    if not path:
        return R.DEFAULT_RIG
    values = section(load_config(path), 'rig', set(NUMERIC))
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f'rig.{key}', f'must be a number, got {value!r}')
    return R.DEFAULT_RIG.with_values(**{k: float(v) for k, v in values.items()})


def write_rig(rig, path, comment=''):
    header = ''.join(f'# {line}\n' for line in comment.splitlines())
    Path(path).write_text(header + yaml.safe_dump({'rig': {n: float(getattr(rig, n)) for n in NUMERIC}},
                                                  sort_keys=False))


def schedule_of(args):
    if args.speed_rpm is not None:
        return R.SpeedSchedule([0.0], [args.speed_rpm]), args.duration or 2.0
    start, stop = args.ramp or (600.0, 1500.0)
    hold = 2.0 if args.hold is None else in_range('--hold', args.hold, 0.0, 1e4, 's')
    ramp_time = in_range('--ramp-time', args.ramp_time, 0.1, 1e4, 's')
    schedule = R.SpeedSchedule.ramp(start, stop, ramp_time, hold)
    return schedule, args.duration or hold + ramp_time


def rig_command(args):
    rig = load_rig(args.params)
    changes = {k: v for k, v in (('eccentricity', args.eccentricity), ('phase', args.phase)) if v is not None}
    rig = rig.with_values(**changes) if changes else rig
    if args.modes:
        return modes_command(rig, args)
    schedule, duration = schedule_of(args)
    in_range('--duration', duration, 0.0, 1e5, 's', low_open=True)
    run = R.RigRun(rig, schedule, args.sample_rate, args.step, args.settle)
    total = int(round(duration * run.sample_rate))
    stop = []
    previous = {sig: signal.signal(sig, lambda *_: stop.append(sig)) for sig in (signal.SIGINT, signal.SIGTERM)}
    bar = Progress('kdf rig', duration, 's of rig time', enabled=not args.no_progress)
    rng = np.random.default_rng(args.seed)
    started = time.monotonic()
    try:
        with RigBagWriter(args.bag, args.storage, rig.eccentricity, rig.phase) as writer:
            # A chunk at a time: Ctrl-C or SIGTERM ends the recording between chunks, and the
            # bag is closed (indexed, with its metadata) with everything up to there.
            while run.sample < total and not stop:
                signals = run.advance(min(int(run.sample_rate // 10) or 1, total - run.sample))
                if args.noise:
                    R.add_noise(signals, rng)
                writer.write(signals, rig.design.geometry.r_pg)
                bar.update(run.sample / run.sample_rate)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        bar.close()
    wall = time.monotonic() - started
    summary = {'bag': str(args.bag), 'storage': args.storage, 'topics': {JOINT_STATES: 'sensor_msgs/msg/JointState',
                                                                         MEASUREMENTS: 'kdf_msgs/msg/RigMeasurement'},
               'duration_s': run.sample / run.sample_rate, 'samples': run.sample, 'messages': writer.messages,
               'sample_rate_hz': run.sample_rate, 'step_s': run.step, 'noise': bool(args.noise),
               'eccentricity': rig.eccentricity, 'phase': rig.phase, 'interrupted': bool(stop),
               'wall_time_s': wall, 'schedule': {'time': schedule.time, 'speed_rpm': schedule.speed_rpm}}
    if args.json:
        print(json.dumps(summary))
    else:
        state = 'interrupted: ' if stop else ''
        print(f"{state}{summary['duration_s']:.3f} s of rig time at {run.sample_rate:g} Hz, "
              f"{summary['messages']} messages in {wall:.1f} s -> {args.bag} ({args.storage})")
    return 0


def modes_command(rig, args):
    speed = 600.0 if args.speed_rpm is None else args.speed_rpm
    modes = R.rig_modes(rig, speed)
    grid = np.linspace(300.0, 3000.0, 28)
    campbell = np.array([R.rig_modes(rig, n).eigenfrequencies_hz[:1] for n in grid])
    from kdf_analysis.plots import campbell_plot
    campbell_plot(np.array([]), [], np.zeros((0, 0)), 'rig (first mode)', '-', args.campbell,
                  line_orders=[1.5, 3.0, 4.5, 6.0], modes=[('first rig mode', grid, campbell)])
    result = {'speed_rpm': speed, 'eigenfrequencies_hz': modes.eigenfrequencies_hz.tolist(),
              'damping_ratios': modes.damping_ratios.tolist(),
              'mode_shapes': {'dofs': ['drive', 'carrier', 'planet'], 'columns': modes.shapes.T.tolist()},
              'resonance_speeds_rpm': {f'{k:g}': 60.0 * modes.eigenfrequencies_hz[0] / k for k in (1.5, 3.0, 4.5)},
              'campbell': str(args.campbell)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f'rig modes at {speed:g} rpm (linearised, mesh loaded):')
        for f, z in zip(modes.eigenfrequencies_hz, modes.damping_ratios):
            print(f'  {f:9.2f} Hz  damping ratio {z:.3f}')
        print('first mode met by order ' + ', '.join(f'{k} at {v:.0f} rpm'
                                                      for k, v in result['resonance_speeds_rpm'].items()))
        print(f'campbell {args.campbell}')
    return 0


def read_recording(args, label):
    from kdf_analysis.rig import fit as rig_fit
    reading = Progress(f'{label}: reading', 1, 'messages', enabled=not args.no_progress)
    rec = rig_fit.recording(read_rig_bag(args.bag, reading.update))
    reading.close()
    return rec


def estimate_command(args):
    from kdf_analysis.rig import fit as rig_fit
    start = load_rig(args.params)
    rec = read_recording(args, 'kdf estimate')
    bar = Progress('kdf estimate', args.max_evaluations, 'model runs', enabled=not args.no_progress)
    started = time.monotonic()
    fitted, report = rig_fit.estimate(rec, start, list(args.fit), args.max_evaluations, bar.update)
    bar.close()
    report.update({'bag': str(args.bag), 'parameter_file': str(args.out), 'wall_time_s': time.monotonic() - started})
    write_rig(fitted, args.out, f'kdf estimate {args.bag}: fitted {", ".join(args.fit)}\n'
                                + '\n'.join(f'{n}: {v["estimate"]:.6g} (95 % {v["ci95"][0]:.4g} .. {v["ci95"][1]:.4g})'
                                            for n, v in report['fitted'].items()))
    if args.json:
        print(json.dumps(report))
    else:
        for name, value in report['fitted'].items():
            print(f"{name:20} {value['estimate']:12.6g}  95 % [{value['ci95'][0]:.5g}, {value['ci95'][1]:.5g}]  "
                  f"(start {value['start']:.5g})")
        print('correlation ' + ', '.join(f'{k} {v:.4f}' for k, v in report['correlation'].items()))
        print(f"cost {report['cost_start']:.4g} -> {report['cost_final']:.4g} in {report['evaluations']} model runs, "
              f"{report['wall_time_s']:.1f} s; parameters {args.out}")
    return 0


def validate_command(args):
    from kdf_analysis.plots import rig_validation_plot
    from kdf_analysis.rig import fit as rig_fit
    rig = load_rig(args.params)
    rec = read_recording(args, 'kdf validate-rig')
    comparison = rig_fit.Comparison(rec)
    signals = rig_fit.simulate(rec, rig)
    d = rec.data
    start = int(np.argmax(comparison.mask))
    length = int(round(in_range('--trace-length', args.trace_length, 0.01, 100.0, 's') * rec.sample_rate))
    window = slice(start, min(start + length, d['time'].size))
    model_trace = np.interp(d['carrier_angle'][window], signals['carrier_angle'], signals['torque_sensor'])
    _, model_cuts = comparison.model_features(signals)
    modes = R.rig_modes(rig.with_values(eccentricity=rec.eccentricity, phase=rec.phase),
                        float(np.median(d['carrier_speed'])) / RPM)
    first = float(modes.eigenfrequencies_hz[0])
    result = {
        'bag': str(args.bag), 'parameters': args.params or 'built-in',
        'trace': {'speed_rpm': float(np.mean(d['carrier_speed'][window]) / RPM), 'eccentricity': rec.eccentricity,
                  'time_s': d['time'][window].tolist(), 'measured': d['torque_sensor_torque'][window].tolist(),
                  'simulated': model_trace.tolist(),
                  'correlation': float(np.corrcoef(d['torque_sensor_torque'][window], model_trace)[0, 1])},
        'orders': [{'order': k, 'speed_rpm': comparison.speed.tolist(),
                    'measured': comparison.amplitudes[:, j].tolist(), 'simulated': model_cuts[:, j].tolist(),
                    'correlation': float(np.corrcoef(comparison.amplitudes[:, j], model_cuts[:, j])[0, 1])}
                   for j, k in enumerate(rig_fit.CUT_ORDERS)],
        'eigenfrequency_hz': first,
        'resonance_speed_rpm': {f'{k:g}': 60.0 * first / k for k in rig_fit.CUT_ORDERS},
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'fig9.json').write_text(json.dumps(result))
    rig_validation_plot(result, out / 'fig9.png')
    result['files'] = [str(out / 'fig9.json'), str(out / 'fig9.png')]
    if args.json:
        print(json.dumps(result))
    else:
        trace = result['trace']
        print(f"(a) torque at {trace['speed_rpm']:.0f} rpm, e = {1e3 * trace['eccentricity']:.1f} mm: correlation "
              f"{trace['correlation']:.4f}")
        for cut in result['orders']:
            print(f"(b) order {cut['order']:g} over {min(cut['speed_rpm']):.0f}-{max(cut['speed_rpm']):.0f} rpm: "
                  f"correlation {cut['correlation']:.4f}")
        print(f"first eigenfrequency {first:.1f} Hz: order 3 at {result['resonance_speed_rpm']['3']:.0f} rpm")
        print('files ' + ' '.join(result['files']))
    return 0
