"""``kdf rig``: the test-rig model run and recorded as a rosbag2, or its modes."""
import json
import signal
import time

from kdf_analysis.app.common import load_rig
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import in_range


def add_parser(commands):
    parser = commands.add_parser(
        'rig', help='run the test-rig model and record it as a rosbag2 (or print its modes)',
        description='Runs the rig model (motor and stand flywheel under speed control, coupling, '
                    'the mechanism with backlash) at a speed or over a speed ramp and records '
                    'what the rig measures into a rosbag2 (/joint_states, /rig/measurements). '
                    'Default: 2 s at 600 rpm, then 600 -> 1500 rpm in 8 s, e = 4 mm. With '
                    '--modes: the eigenfrequencies and a Campbell diagram instead.')
    add = parser.add_argument
    add('--speed-rpm', type=float,
        help='a constant speed (rpm); with --modes the speed of the linearisation (default 600)')
    add('--ramp', nargs=2, type=float, metavar=('START', 'STOP'),
        help='a ramp (rpm; default 600 1500)')
    add('--hold', type=float, help='s at the ramp\'s start speed first (default 2)')
    add('--ramp-time', type=float, default=8.0, help='s of the ramp (default 8)')
    add('--duration', type=float,
        help='s of recording (default: hold + ramp, or 2 at a constant speed)')
    add('--eccentricity', type=float, help='m (default 0.004)')
    add('--phase', type=float, help='rad: center gear angle (default 0)')
    add('--params', metavar='FILE.yaml',
        help='rig parameters (a rig: section; kdf estimate writes one)')
    add('--bag', default='kdf-rig-bag', help='the new bag folder (default kdf-rig-bag)')
    add('--storage', default='mcap', help='mcap (default) or sqlite3')
    add('--noise', action='store_true',
        help='add sensor noise (torque 0.3 N m, rod force 15 N, acceleration 0.2 rad/s^2, one '
             'sigma)')
    add('--seed', type=int, default=0, help='seed of the noise (default 0)')
    add('--sample-rate', type=float, default=5000.0, help='Hz (default 5000)')
    add('--step', type=float, default=5e-5, help='integrator step, s (default 5e-5)')
    add('--settle', type=float, default=1.0,
        help='s run before the recording starts (default 1)')
    add('--modes', action='store_true',
        help='print the eigenfrequencies and write the Campbell diagram')
    add('--campbell', default='kdf-rig-campbell.png', help='Campbell PNG of --modes')
    add('--json', action='store_true', help='print the result as one JSON object')
    add('--no-progress', action='store_true', help='do not show progress on stderr')
    return parser


def schedule_of(args):
    """(the speed schedule, s of recording) of the constant speed or the ramp asked for."""
    from kdf_sim.rig.model import SpeedSchedule
    if args.speed_rpm is not None:
        return SpeedSchedule([0.0], [args.speed_rpm]), args.duration or 2.0
    start, stop = args.ramp or (600.0, 1500.0)
    hold = 2.0 if args.hold is None else in_range('--hold', args.hold, 0.0, 1e4, 's')
    ramp_time = in_range('--ramp-time', args.ramp_time, 0.1, 1e4, 's')
    schedule = SpeedSchedule.ramp(start, stop, ramp_time, hold)
    return schedule, args.duration or hold + ramp_time


def main(args, ros):
    from kdf_analysis.rig.recording import JOINT_STATES, MEASUREMENTS
    rig = load_rig(args.params)
    changes = {k: v for k, v in (('eccentricity', args.eccentricity), ('phase', args.phase))
               if v is not None}
    rig = rig.with_values(**changes) if changes else rig
    if args.modes:
        return modes(rig, args)
    schedule, duration = schedule_of(args)
    in_range('--duration', duration, 0.0, 1e5, 's', low_open=True)
    run, messages, stopped, wall = record(rig, schedule, duration, args)
    summary = {'bag': str(args.bag), 'storage': args.storage,
               'topics': {JOINT_STATES: 'sensor_msgs/msg/JointState',
                          MEASUREMENTS: 'kdf_msgs/msg/RigMeasurement'},
               'duration_s': run.sample / run.sample_rate, 'samples': run.sample,
               'messages': messages, 'sample_rate_hz': run.sample_rate, 'step_s': run.step,
               'noise': bool(args.noise), 'eccentricity': rig.eccentricity, 'phase': rig.phase,
               'interrupted': stopped, 'wall_time_s': wall,
               'schedule': {'time': schedule.time, 'speed_rpm': schedule.speed_rpm}}
    if args.json:
        print(json.dumps(summary))
    else:
        state = 'interrupted: ' if stopped else ''
        print(f"{state}{summary['duration_s']:.3f} s of rig time at {run.sample_rate:g} Hz, "
              f"{summary['messages']} messages in {wall:.1f} s -> {args.bag} ({args.storage})")
    return 0


def record(rig, schedule, duration, args):
    """Runs the rig over ``duration`` s of ``schedule`` into the bag of ``args``; returns (the
    run, messages written, whether Ctrl-C or SIGTERM ended it early, wall s)."""
    import numpy as np

    from kdf_analysis.rig.recording import RigBagWriter
    from kdf_sim.rig import model as R
    run = R.RigRun(rig, schedule, args.sample_rate, args.step, args.settle)
    total = int(round(duration * run.sample_rate))
    stop = []
    previous = {sig: signal.signal(sig, lambda signum, _frame: stop.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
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
    return run, writer.messages, bool(stop), time.monotonic() - started


def modes(rig, args):
    """``kdf rig --modes``: the eigenfrequencies at ``--speed-rpm`` and the Campbell diagram of
    the first mode."""
    import numpy as np

    from kdf_analysis.plots import campbell_plot
    from kdf_sim.rig.model import rig_modes
    speed = 600.0 if args.speed_rpm is None else args.speed_rpm
    linear = rig_modes(rig, speed)
    grid = np.linspace(300.0, 3000.0, 28)
    campbell = np.array([rig_modes(rig, n).eigenfrequencies_hz[:1] for n in grid])
    campbell_plot(np.array([]), [], np.zeros((0, 0)), 'rig (first mode)', '-', args.campbell,
                  line_orders=[1.5, 3.0, 4.5, 6.0], modes=[('first rig mode', grid, campbell)])
    first = linear.eigenfrequencies_hz[0]
    result = {'speed_rpm': speed, 'eigenfrequencies_hz': linear.eigenfrequencies_hz.tolist(),
              'damping_ratios': linear.damping_ratios.tolist(),
              'mode_shapes': {'dofs': ['drive', 'carrier', 'planet'],
                              'columns': linear.shapes.T.tolist()},
              'resonance_speeds_rpm': {f'{k:g}': 60.0 * first / k for k in (1.5, 3.0, 4.5)},
              'campbell': str(args.campbell)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f'rig modes at {speed:g} rpm (linearised, mesh loaded):')
        for f, z in zip(linear.eigenfrequencies_hz, linear.damping_ratios, strict=True):
            print(f'  {f:9.2f} Hz  damping ratio {z:.3f}')
        print('first mode met by order ' + ', '.join(
            f'{k} at {v:.0f} rpm' for k, v in result['resonance_speeds_rpm'].items()))
        print(f'campbell {args.campbell}')
    return 0
