"""``kdf orders BAG``: offline order tracking of a recorded bag (any rosbag2 with
sensor_msgs/JointState)."""
import csv
import math

from kdf_sim.common.progress import Progress
from kdf_sim.common.units import CYCLE, REVOLUTION, RPM
from kdf_sim.common.validation import InputError, in_range, shown

UNITS = {'position': 'rad', 'velocity': 'rad/s', 'effort': 'N m'}
FILES = ('orders.csv', 'orders.json', 'map.png', 'campbell.png', 'cuts.png')
MAX_ORDERS = 100           # values of --orders
WINDOW_RANGE = (0.1, 1000.0)  # rad, of --window-angle and --hop-angle (as the analysis node's)
MAX_WORK = 4e9             # samples x windows over each x orders: some minutes of tracking
MAX_MEMORY = 1e9           # bytes the estimates of one run may take
PLOTTED_WINDOWS = 1000     # the PNGs show at most this many windows, evenly spread


def add_parser(commands):
    parser = commands.add_parser(
        'orders', help='offline order tracking of a recorded bag (any rosbag2 with '
                       'sensor_msgs/JointState)',
        description='Tracks orders of one joint signal of a JointState topic in a rosbag2 (MCAP '
                    'or sqlite3): the shaft angle is that joint\'s position (or --angle-joint), '
                    'unwrapped and counted from the cycle start. Writes orders.csv, orders.json, '
                    'map.png and cuts.png into --out.')
    parser.add_argument('bag', metavar='BAG', help='the bag folder (or file)')
    parser.add_argument('--topic', default='/joint_states',
                        help='JointState topic (default /joint_states)')
    parser.add_argument('--joint', default='crankshaft',
                        help='joint whose signal is tracked (default crankshaft)')
    parser.add_argument('--field', default='velocity',
                        help='position, velocity or effort (default velocity)')
    parser.add_argument('--angle-joint',
                        help='joint whose position is the shaft angle (default: --joint)')
    parser.add_argument('--angle-from-speed', action='store_true',
                        help='integrate the angle joint\'s velocity for the angle (a record '
                             'without angles; phases then refer to the first sample)')
    parser.add_argument('--orders', nargs='+', type=float, default=[1.5, 3.0],
                        help=f'orders, each in (0, 1000], at most {MAX_ORDERS} (default 1.5 3)')
    parser.add_argument('--window-angle', type=float, default=CYCLE,
                        help='window in shaft angle (rad, 0.1 to 1000; default 4 pi, one '
                             'four-stroke cycle)')
    parser.add_argument('--hop-angle', type=float, default=REVOLUTION,
                        help='shaft angle between windows (rad, 0.1 to --window-angle; '
                             'default 2 pi)')
    parser.add_argument('--map-max-order', type=float, default=12.0,
                        help='highest order of the map (0.5 to 200; default 12)')
    parser.add_argument('--out', default='kdf-orders',
                        help='folder for the files (default kdf-orders)')
    parser.add_argument('--json', action='store_true', help='print the result as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def main(args, ros):
    import numpy as np

    from kdf_analysis.bags.reader import read_joint_signal
    from kdf_analysis.orders.tracker import track
    from kdf_sim.common.outputs import dumps, output_folder, write_file
    window, hop = check_options(args)
    if not args.out:
        raise InputError('--out', 'is empty: give a folder')
    out = output_folder(args.out, '--out')
    reading = Progress('kdf orders: reading', 1, 'messages', enabled=not args.no_progress)
    t, a, x = read_joint_signal(args.bag, args.topic, args.joint, args.field, args.angle_joint,
                                reading.update, args.angle_from_speed)
    reading.close()
    map_orders = np.arange(0.5, args.map_max_order + 0.25, 0.5)
    tracked = sorted(set(float(k) for k in args.orders) | set(map_orders.tolist()))
    check_work(t, a, x, window, hop, len(tracked), len(args.orders))
    bar = Progress('kdf orders: tracking', len(t), 'samples', enabled=not args.no_progress)
    estimates = track(t, a, x, tracked, window, hop, progress=bar.update)
    bar.close()
    if not estimates:
        raise InputError('BAG', no_windows(args, t, a, x))
    result = tracks(args, len(t), estimates, tracked)
    result['skipped_samples'] = int(len(t) - np.count_nonzero(usable(t, a, x)))
    write_file(out / 'orders.csv', lambda stream: write_rows(result['orders'], stream))
    write_file(out / 'orders.json', lambda stream: stream.write(dumps(result)))
    plot(args, estimates, tracked, map_orders, result['orders'], out)
    result['files'] = [str(out / name) for name in FILES]
    if args.json:
        print(dumps(result))
    else:
        speed_rpm = result['orders'][0]['speed_rpm']
        print(f"{result['samples']} samples, {result['windows']} windows over "
              f"{min(speed_rpm):.0f}-{max(speed_rpm):.0f} rpm")
        for cut in result['orders']:
            print(f"order {cut['order']:g}: amplitude {span(cut['amplitude'])} "
                  f"{UNITS[args.field]}")
        if result['skipped_samples']:
            print(f"{result['skipped_samples']} samples skipped (NaN, infinite or beyond 1e12 "
                  'rad)')
        print('files ' + ' '.join(result['files']))
    return 0


def check_options(args):
    """The orders, map, window and hop of the command line, checked before the bag is read:
    (window, hop) in rad."""
    if len(args.orders) > MAX_ORDERS:
        raise InputError('--orders', f'at most {MAX_ORDERS} orders, got {len(args.orders)}')
    for i, k in enumerate(args.orders):
        in_range(f'--orders[{i}]', k, 0.0, 1000.0, low_open=True)
    in_range('--map-max-order', args.map_max_order, 0.5, 200.0)
    window = in_range('--window-angle', args.window_angle, *WINDOW_RANGE, 'rad')
    hop = in_range('--hop-angle', args.hop_angle, WINDOW_RANGE[0], window, 'rad')
    return window, hop


def usable(t, a, x):
    """The samples the tracker takes: time, angle and value finite, the angle within
    +-MAX_ANGLE."""
    import numpy as np

    from kdf_analysis.orders.tracker import MAX_ANGLE
    with np.errstate(invalid='ignore'):
        return np.isfinite(t) & np.isfinite(x) & (np.abs(a) <= MAX_ANGLE)


def check_work(t, a, x, window, hop, tracked, cuts):
    """InputError (naming --hop-angle) if tracking the record would take more than MAX_WORK
    (samples x windows over each x orders) or its estimates more than MAX_MEMORY bytes."""
    import numpy as np
    keep = usable(t, a, x)
    samples = int(np.count_nonzero(keep))
    # The angle covered without restarts: steps forward of at most a window.
    covered = float(np.sum(np.clip(np.diff(a[keep]), 0.0, window))) if samples > 1 else 0.0
    windows = covered / hop + 1
    work = samples * (window / hop) * tracked
    memory = windows * (1000 + 40 * tracked + 200 * cuts)
    if work > MAX_WORK or memory > MAX_MEMORY:
        raise InputError('--hop-angle', f'{samples} samples over {covered / REVOLUTION:.4g} '
                                        f'revolutions in about {windows:.3g} windows of '
                                        f'{tracked} orders are more than one run tracks '
                                        f'({work:.2g} of {MAX_WORK:.0g} sample-orders, '
                                        f'{memory / 1e9:.2g} of {MAX_MEMORY / 1e9:.0f} GB): give '
                                        'a larger --hop-angle, a lower --map-max-order, fewer '
                                        '--orders or a part of the record')


def no_windows(args, t, a, x):
    """Why a record gave no estimate (the tracker needs a window and a hop of shaft angle
    turned forward, the stamps increasing, without a gap of more than a window)."""
    import numpy as np
    keep = usable(t, a, x)
    angle = (f"the {'velocity' if args.angle_from_speed else 'position'} of "
             f'{shown(args.angle_joint or args.joint)}')
    bad = len(t) - int(np.count_nonzero(keep))
    if np.count_nonzero(keep) < 2:
        return f'{bad} of {len(t)} samples are NaN, infinite or beyond 1e12 rad: none to track'
    t, a = t[keep], a[keep]
    if t[-1] <= t[0]:
        return f'the header stamps do not advance (all {t[0]:.9g} s): no speed to track at'
    if a[-1] <= a[0]:
        return (f'the shaft angle ({angle}) does not advance: {a[0]:.6g} rad at the first '
                f'sample, {a[-1]:.6g} rad at the last; kdf orders tracks a shaft turning '
                'forward')
    need = (args.window_angle + args.hop_angle) / REVOLUTION
    steps, da = np.diff(t), np.diff(a)
    restarts = int(np.count_nonzero((steps <= 0) | (da < 0) | (da > args.window_angle)))
    if restarts:
        breaks = np.flatnonzero((steps <= 0) | (da < 0) | (da > args.window_angle))
        starts, ends = np.r_[0, breaks + 1], np.r_[breaks, len(a) - 1]
        longest = float(np.max(a[ends] - a[starts])) / REVOLUTION
        return (f'the tracking restarts {restarts} times (a stamp not after the one before, '
                'the angle going back or jumping by more than --window-angle); the longest '
                f'stretch without a restart covers {longest:.2f} revolutions, less than a '
                f'window and a hop ({need:.2f})')
    return (f'the record covers {(a[-1] - a[0]) / REVOLUTION:.2f} revolutions, less than one '
            f'window of {args.window_angle / REVOLUTION:.2f} and a hop '
            f'({need:.2f} revolutions)')


def span(values):
    """'low .. high' of the finite ``values``; the estimates that are not finite (a signal
    beyond about 1e307) are null in the JSON and empty in the CSV."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return 'not finite'
    return f'{min(finite):.4g} .. {max(finite):.4g}'


def tracks(args, samples, estimates, tracked):
    """The result of ``kdf orders``: what was tracked, and per order of ``--orders`` its time
    (s), speed (rpm), amplitude, phase (rad) and amplitude uncertainty by window."""
    speed_rpm = [e.speed / RPM for e in estimates]
    times = [e.time for e in estimates]

    def cut(order):
        j = tracked.index(float(order))
        return {'order': float(order), 'time_s': times, 'speed_rpm': speed_rpm,
                'amplitude': [float(e.amplitudes[j]) for e in estimates],
                'phase_rad': [float(e.phases[j]) for e in estimates],
                'amplitude_uncertainty': [float(e.amplitude_uncertainties[j]) for e in estimates]}
    return {
        'bag': str(args.bag), 'topic': args.topic, 'joint': args.joint, 'field': args.field,
        'angle_joint': args.angle_joint or args.joint, 'angle_from_speed': args.angle_from_speed,
        'samples': int(samples), 'windows': len(estimates),
        'window_angle': args.window_angle, 'hop_angle': args.hop_angle,
        'orders': [cut(k) for k in args.orders],
        'overall_level': [e.overall_level for e in estimates],
    }


def write_csv(cuts, path):
    """orders.csv: one row per order and window, written whole (or not at all)."""
    from kdf_sim.common.outputs import write_file
    write_file(path, lambda stream: write_rows(cuts, stream))


def write_rows(cuts, stream):
    """The rows of orders.csv into ``stream``; a value that is not finite is an empty field."""
    writer = csv.writer(stream)
    writer.writerow(['order', 'time_s', 'speed_rpm', 'amplitude', 'phase_rad',
                     'amplitude_uncertainty'])
    for cut in cuts:
        for row in zip(cut['time_s'], cut['speed_rpm'], cut['amplitude'], cut['phase_rad'],
                       cut['amplitude_uncertainty'], strict=True):
            writer.writerow([cut['order'], *('' if not math.isfinite(v) else v for v in row)])


def plot(args, estimates, tracked, map_orders, cuts, out):
    """map.png and campbell.png of the orders up to ``--map-max-order``; cuts.png of
    ``--orders``. At most PLOTTED_WINDOWS windows (evenly spread), values that are not
    finite left out."""
    import numpy as np

    from kdf_analysis.plots import campbell_plot, order_cuts_plot, order_map_plot
    plotted = np.unique(np.linspace(0, len(estimates) - 1,
                                    min(len(estimates), PLOTTED_WINDOWS)).round().astype(int))
    speed_rpm = np.array(cuts[0]['speed_rpm'])[plotted]
    columns = [tracked.index(k) for k in map_orders.tolist()]
    amplitudes = np.array([[estimates[i].amplitudes[j] for j in columns] for i in plotted])
    amplitudes[~np.isfinite(amplitudes)] = np.nan
    picked = [{'order': cut['order'], 'speed_rpm': speed_rpm,
               'amplitude': [_plotted(cut['amplitude'][i]) for i in plotted]} for cut in cuts]
    title = shown(f'{args.topic} {args.joint} {args.field}', 120, quote=False)
    unit = UNITS[args.field]
    order_map_plot(speed_rpm, map_orders, amplitudes, title, unit, out / 'map.png')
    campbell_plot(speed_rpm, map_orders, amplitudes, title, unit, out / 'campbell.png',
                  line_orders=[float(k) for k in args.orders])
    order_cuts_plot(picked, title, unit, out / 'cuts.png')


def _plotted(value):
    return value if math.isfinite(value) else math.nan
