"""``kdf rig``: the test-rig model run and recorded as a rosbag2, or its modes.

Every option is checked, against the others too, before anything is written. The recording
goes into the new ``--bag`` folder as it is made (so that a recording killed outright can be
recovered, ``kdf recover``); a recording that fails is removed whole, one stopped by Ctrl-C
or SIGTERM is closed complete up to there (removed if it holds nothing yet)."""
import shutil
import signal
import time
from pathlib import Path

from kdf_analysis.app.common import add_project, load_rig, project_of
from kdf_sim.common.outputs import ResourceError, dumps, output_file, output_folder
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError, finite, in_range, integer, shown

SPEED_RPM = (30.0, 6000.0)  # the rig model's set-points
HOLD, RAMP, RAMP_TIME = 2.0, (600.0, 1500.0), 8.0
MAX_DURATION = 1e5  # s recorded
MAX_STEPS = 2.02e9  # integration steps of a run: the longest at the default step, 30 min
BYTES_PER_SAMPLE = 400  # on disk, both storages (two messages a sample; measured 375-400)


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
    add('--ramp-time', type=float, help='s of the ramp (default 8)')
    add('--duration', type=float,
        help='s of recording (default: hold + ramp, or 2 at a constant speed)')
    add('--eccentricity', type=float, help='m (default 0.004)')
    add('--phase', type=float, help='rad: center gear angle (default 0)')
    add('--params', metavar='FILE.yaml',
        help='rig parameters (a rig: section; kdf estimate writes one)')
    add_project(parser, 'its rig section and KDF mechanism, under --params')
    add('--bag', default='kdf-rig-bag', help='the new bag folder (default kdf-rig-bag)')
    add('--storage', default='mcap', help='mcap (default) or sqlite3')
    add('--noise', action='store_true',
        help='add sensor noise (torque 0.3 N m, rod force 15 N, acceleration 0.2 rad/s^2, one '
             'sigma)')
    add('--seed', type=int, default=0, help='seed of the noise (default 0)')
    add('--sample-rate', type=float, default=5000.0, help='Hz (default 5000)')
    add('--step', type=float,
        help='integrator step, s (default 5e-5, or the sample period if that is shorter)')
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
        if args.ramp or args.hold is not None or args.ramp_time is not None:
            raise InputError('--speed-rpm', 'is a constant speed: give it without --ramp, '
                                            '--hold and --ramp-time')
        speed = in_range('--speed-rpm', args.speed_rpm, *SPEED_RPM, 'rpm')
        schedule, default = SpeedSchedule([0.0], [speed]), 2.0
    else:
        start, stop = (in_range('--ramp', n, *SPEED_RPM, 'rpm') for n in (args.ramp or RAMP))
        hold = HOLD if args.hold is None else in_range('--hold', args.hold, 0.0, 1e4, 's')
        ramp_time = in_range('--ramp-time', RAMP_TIME if args.ramp_time is None
                             else args.ramp_time, 0.1, 1e4, 's')
        schedule, default = SpeedSchedule.ramp(start, stop, ramp_time, hold), hold + ramp_time
    if args.duration is None:
        return schedule, in_range('--duration', default, 0.0, MAX_DURATION, 's', low_open=True)
    return schedule, in_range('--duration', args.duration, 0.0, MAX_DURATION, 's',
                              low_open=True)


def run_options(args, duration):
    """(sample rate Hz, step s, settle s, seed) of ``args``, each in its range and the work
    bounded: the step at most the sample period, the steps of settling and recording at most
    MAX_STEPS."""
    from kdf_sim.rig.model import STEP, STEP_RANGE
    rate = in_range('--sample-rate', args.sample_rate, 10.0, 1e6, 'Hz')
    low, high = STEP_RANGE[0], min(STEP_RANGE[1], 1.0 / rate)
    step = min(STEP, 1.0 / rate) if args.step is None else finite('--step', args.step)
    if not low <= step <= high * (1 + 1e-9):
        raise InputError('--step', f'must be in [{low:g}, {high:g}] s (at most 1e-3 s and the '
                                   f'sample period 1 / --sample-rate), got {step:g} s')
    settle = in_range('--settle', args.settle, 0.0, 1e3, 's')
    seed = integer('--seed', args.seed, 0, 2 ** 63 - 1)
    steps = (settle + duration) / step
    if steps > MAX_STEPS:
        raise InputError('--duration', f'{settle:g} s of settling and {duration:g} s recorded '
                                       f'at a step of {step:g} s are {steps:.3g} integration '
                                       f'steps, at most {MAX_STEPS:.3g} (about half an hour): '
                                       'a shorter --duration or a larger --step')
    return rate, step, settle, seed


def check_bag(args, samples):
    """``--bag`` and ``--storage`` before the work: a storage kdf writes, a new folder in a
    folder that can be written, a disk with room for ``samples`` (ResourceError if not)."""
    from kdf_analysis.rig.recording import STORAGES
    if args.storage not in STORAGES:
        raise InputError('--storage', f'{shown(args.storage)} is not one of {", ".join(STORAGES)}')
    bag = Path(args.bag)
    name = shown(str(bag), 200, quote=False)
    if not str(args.bag):
        raise InputError('--bag', 'is empty: give a new folder')
    try:
        bag.lstat()
    except FileNotFoundError:
        pass
    except OSError as error:  # a name too long, a loop of links, a folder not searchable
        raise InputError('--bag', f'{name} cannot be a folder: {error.strerror}') from None
    else:
        raise InputError('--bag', f'{name} exists: give a new folder')
    parent = output_folder(bag.parent, '--bag')
    need, free = samples * BYTES_PER_SAMPLE + 1e6, shutil.disk_usage(parent).free
    if need > free:
        raise ResourceError(f'--bag: {samples} samples need about {need / 1e9:.3g} GB, the disk '
                            f'of {shown(str(parent.resolve()), 200, quote=False)} has '
                            f'{free / 1e9:.3g} GB free')


def main(args, ros):
    from kdf_analysis.rig.recording import JOINT_STATES, MEASUREMENTS
    rig = load_rig(args.params, project_of(args))
    changes = {k: v for k, v in (('eccentricity', args.eccentricity), ('phase', args.phase))
               if v is not None}
    rig = rig.with_values(**changes) if changes else rig
    if args.modes:
        return modes(rig, args)
    schedule, duration = schedule_of(args)
    options = run_options(args, duration)
    check_bag(args, int(round(duration * options[0])))
    run, messages, stopped, wall = record(rig, schedule, duration, options, args)
    summary = {'bag': str(args.bag), 'storage': args.storage,
               'topics': {JOINT_STATES: 'sensor_msgs/msg/JointState',
                          MEASUREMENTS: 'kdf_msgs/msg/RigMeasurement'},
               'duration_s': run.sample / run.sample_rate, 'samples': run.sample,
               'messages': messages, 'sample_rate_hz': run.sample_rate, 'step_s': run.step,
               'noise': bool(args.noise), 'eccentricity': rig.eccentricity, 'phase': rig.phase,
               'interrupted': stopped, 'wall_time_s': wall,
               'schedule': {'time': schedule.time, 'speed_rpm': schedule.speed_rpm}}
    if args.json:
        print(dumps(summary))
    else:
        state = 'interrupted: ' if stopped else ''
        print(f"{state}{summary['duration_s']:.3f} s of rig time at {run.sample_rate:g} Hz, "
              f"{summary['messages']} messages in {wall:.1f} s -> {args.bag} ({args.storage})")
    return 0


def record(rig, schedule, duration, options, args):
    """Runs the rig over ``duration`` s of ``schedule`` into the bag of ``args``; returns (the
    run, messages written, whether Ctrl-C or SIGTERM ended it early, wall s). The bag is
    removed whole if the recording fails, or if a signal stops it before its first sample."""
    import numpy as np

    from kdf_analysis.rig.recording import RigBagWriter
    from kdf_sim.rig import model as R
    rate, step, settle, seed = options
    try:
        run = R.RigRun(rig, schedule, rate, step, settle)
    except R.Diverged as error:
        raise diverged(error) from None
    total = int(round(duration * run.sample_rate))
    writer = RigBagWriter(args.bag, args.storage, rig.eccentricity, rig.phase)
    rng = np.random.default_rng(seed)
    stop = []
    previous = {sig: signal.signal(sig, lambda signum, _frame: stop.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    bar = Progress('kdf rig', duration, 's of rig time', enabled=not args.no_progress)
    started = time.monotonic()
    try:
        with writer:
            # A chunk at a time: Ctrl-C or SIGTERM ends the recording between chunks, and the
            # bag is closed (indexed, with its metadata) with everything up to there.
            while run.sample < total and not stop:
                signals = run.advance(min(int(run.sample_rate // 10) or 1, total - run.sample))
                if args.noise:
                    R.add_noise(signals, rng)
                writer.write(signals, rig.design.geometry.r_pg)
                bar.update(run.sample / run.sample_rate)
        if stop and not run.sample:
            raise stopped_by(stop[0])
    except BaseException as error:
        if writer.opened:
            shutil.rmtree(writer.path, ignore_errors=True)
        if isinstance(error, R.Diverged):
            raise diverged(error) from None
        if isinstance(error, OSError) and not isinstance(error, ResourceError):
            raise ResourceError(f'--bag: {shown(str(writer.path), 200, quote=False)} cannot be '
                                f'written: {error.strerror or error}') from None
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        bar.close()
    return run, writer.messages, bool(stop), time.monotonic() - started


def diverged(error):
    """The one line for a run of the rig model that diverged."""
    where = ' (in the settling before the recording)' if error.time < 0 else ''
    return InputError('--step', f'the rig model diverged at t = {error.time:.4g} s{where} with a '
                                f'step of {error.step:.3g} s: give a smaller --step (or less '
                                'extreme --params)')


def stopped_by(signum):
    """The exception of Ctrl-C or SIGTERM, as the kdf command reports them."""
    from kdf_analysis.app.main import Terminated
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated()


def modes(rig, args):
    """``kdf rig --modes``: the eigenfrequencies at ``--speed-rpm`` and the Campbell diagram of
    the first mode (the coupling's: drive against carrier)."""
    import numpy as np

    from kdf_analysis.plots import campbell_plot
    from kdf_sim.rig.model import rig_modes
    speed = 600.0 if args.speed_rpm is None else in_range('--speed-rpm', args.speed_rpm,
                                                           *SPEED_RPM, 'rpm')
    output_file(args.campbell, '--campbell')
    linear = rig_modes(rig, speed)
    grid = np.linspace(300.0, 3000.0, 28)
    campbell = np.array([[rig_modes(rig, n).coupling_hz] for n in grid])
    campbell_plot(np.array([]), [], np.zeros((0, 0)), 'rig (first mode)', '-', args.campbell,
                  line_orders=[1.5, 3.0, 4.5, 6.0], modes=[('first rig mode', grid, campbell)])
    first = linear.coupling_hz
    result = {'speed_rpm': speed, 'eigenfrequencies_hz': linear.eigenfrequencies_hz.tolist(),
              'damping_ratios': linear.damping_ratios.tolist(),
              'mode_shapes': {'dofs': ['drive', 'carrier', 'planet'],
                              'columns': linear.shapes.T.tolist()},
              'resonance_speeds_rpm': {f'{k:g}': 60.0 * first / k for k in (1.5, 3.0, 4.5)},
              'campbell': str(args.campbell)}
    if args.json:
        print(dumps(result))
    else:
        print(f'rig modes at {speed:g} rpm (linearised, mesh loaded):')
        for f, z in zip(linear.eigenfrequencies_hz, linear.damping_ratios, strict=True):
            print(f'  {f:9.2f} Hz  damping ratio {z:.3f}')
        print('first mode met by order ' + ', '.join(
            f'{k} at {v:.0f} rpm' for k, v in result['resonance_speeds_rpm'].items()))
        print(f'campbell {args.campbell}')
    return 0
