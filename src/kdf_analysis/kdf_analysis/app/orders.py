"""``kdf orders BAG``: offline order tracking of a recorded bag: a JointState signal, or any
signal named by path with its shaft angle from another topic, a speed or a pulse train; a
campaign of bags (several, a folder of them, a glob) in parallel processes with one
summary."""
import csv
import functools
import math
from pathlib import Path

from kdf_analysis.app.common import add_scheduler_option, on_scheduler
from kdf_analysis.bags.options import add_signal_options, path_request
from kdf_sim.common.progress import Progress
from kdf_sim.common.units import REVOLUTION, RPM
from kdf_sim.common.validation import InputError, in_range, integer, shown

UNITS = {'position': 'rad', 'velocity': 'rad/s', 'effort': 'N m'}
DEFAULT_WINDOW = 'hann'  # and DEFAULT_REVS: from the run-up accuracy against the peer (README)
DEFAULT_REVS = 12.0
FILES = ('orders.csv', 'orders.json', 'map.png', 'campbell.png', 'cuts.png', 'order_map.npz',
         'order_map.json')
WINDOWS = ('rectangular', 'hann', 'flattop')
REVS_RANGE = (0.02, 159.0)  # of --window-revs: the --window-angle range in revolutions
MAX_ORDERS = 100           # values of --orders
WINDOW_RANGE = (0.1, 1000.0)  # rad, of --window-angle and --hop-angle (as the analysis node's)
MAX_WORK = 4e9             # samples x windows over each x orders: some minutes of tracking
MAX_MEMORY = 1e9           # bytes the estimates of one run may take
PLOTTED_WINDOWS = 1000     # the PNGs show at most this many windows, evenly spread
JOINT_DEFAULTS = {'topic': '/joint_states', 'joint': 'crankshaft', 'field': 'velocity',
                  'angle_joint': None}


def add_parser(commands):
    parser = commands.add_parser(
        'orders', help='offline order tracking of a recorded bag (any rosbag2: a JointState '
                       'signal, or any signal by path)',
        description='Tracks orders of a signal in a rosbag2 (MCAP or sqlite3): by default one '
                    'joint signal of a JointState (or kdf_msgs/SampleBlock) topic, the shaft '
                    'angle that joint\'s position (or --angle-joint), unwrapped and counted from '
                    'the cycle start; with --signal TOPIC:FIELD any numeric field of any message, '
                    'the angle from --angle, --angle-from-speed or --angle-from-pulses (another '
                    'topic and rate too). Writes orders.csv, orders.json, map.png, campbell.png, '
                    'cuts.png and the map as arrays (order_map.npz, order_map.json) into --out; '
                    'with --method vold-kalman also the order waveforms (order_waveforms.npz, '
                    'order_waveforms.csv). Several bags, a folder of bags or a glob are a '
                    'campaign: each bag\'s files in a folder of its own under --out, tracked in '
                    '--workers processes, and campaign.json / campaign.csv beside them.')
    parser.add_argument('bag', metavar='BAG',
                        help='the bag folder (or file), a folder of bags, or a glob (quoted)')
    parser.add_argument('more_bags', metavar='BAG', nargs='*', help='more bags: a campaign')
    parser.add_argument('--topic', default=JOINT_DEFAULTS['topic'],
                        help='JointState or SampleBlock topic (default /joint_states)')
    parser.add_argument('--joint', default=JOINT_DEFAULTS['joint'],
                        help='joint whose signal is tracked (default crankshaft; in blocks, '
                             'the channel JOINT/FIELD)')
    parser.add_argument('--field', default=JOINT_DEFAULTS['field'],
                        help='position, velocity or effort (default velocity)')
    parser.add_argument('--angle-joint',
                        help='joint whose position is the shaft angle (default: --joint)')
    add_signal_options(parser, 'the signal to track by path (e.g. /flange:wrench.torque.z), '
                               'instead of --topic/--joint/--field', 'the shaft angle',
                       speed_flag=True)
    parser.add_argument('--orders', nargs='+', type=float, default=[1.5, 3.0],
                        help=f'orders, each in (0, 1000], at most {MAX_ORDERS} (default 1.5 3)')
    parser.add_argument('--method', choices=('tracked', 'vold-kalman'), default='tracked',
                        help='tracked: angle-domain windows (default); vold-kalman: the '
                             'Vold-Kalman order filter for --orders (the map stays tracked)')
    parser.add_argument('--bandwidth', type=float, default=1.0,
                        help='vold-kalman: -3 dB bandwidth of the envelopes (Hz, 0.01 to 1000; '
                             'default 1)')
    parser.add_argument('--remove', nargs='+', type=float, default=[],
                        help='vold-kalman: write the signal with these of --orders removed')
    parser.add_argument('--window', choices=WINDOWS, default=DEFAULT_WINDOW,
                        help=f'window shape (default {DEFAULT_WINDOW})')
    parser.add_argument('--window-revs', type=float,
                        help=f'window in revolutions ({REVS_RANGE[0]:g} to {REVS_RANGE[1]:g}; '
                             'instead of --window-angle)')
    parser.add_argument('--window-angle', type=float, default=DEFAULT_REVS * REVOLUTION,
                        help=f'window in shaft angle (rad, 0.1 to 1000; default '
                             f'{DEFAULT_REVS * REVOLUTION:.4g}, {DEFAULT_REVS:g} revolutions)')
    parser.add_argument('--hop-angle', type=float, default=REVOLUTION,
                        help='shaft angle between windows (rad, 0.1 to --window-angle; '
                             'default 2 pi)')
    parser.add_argument('--cut', nargs='+', type=float, default=[],
                        help='further orders to cut out (cuts.png, order_map.*), any in (0, 1000]')
    parser.add_argument('--map-max-order', type=float, default=12.0,
                        help='highest order of the map (0.5 to 200; default 12)')
    parser.add_argument('--out', default='kdf-orders',
                        help='folder for the files (default kdf-orders)')
    parser.add_argument('--json', action='store_true', help='print the result as one JSON object')
    parser.add_argument('--no-plots', action='store_true',
                        help='draw no map.png, campbell.png, cuts.png (in a campaign of many '
                             'bags the drawing takes most of the time)')
    parser.add_argument('--workers', type=int, default=2,
                        help='processes of a campaign (1 to 64; default 2)')
    add_scheduler_option(parser)  # a campaign's bags as tasks of a Dask cluster
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def main(args, ros):
    from kdf_analysis.bags.campaign import expand, run_campaign
    from kdf_sim.common.outputs import dumps, output_folder
    window, hop = check_options(args)
    request = signal_request(args)
    if not args.out:
        raise InputError('--out', 'is empty: give a folder')
    out = output_folder(args.out, '--out')
    bags, campaign = expand([args.bag, *args.more_bags])
    if campaign:
        before_fork()
        with on_scheduler(args):
            return run_campaign(args, bags, out, functools.partial(orders_of, request=request,
                                                                   window=window, hop=hop,
                                                                   show=False))
    result = orders_of(args, out, request, window, hop, not args.no_progress)
    if args.json:
        print(dumps(result))
        return 0
    speed_rpm = result['orders'][0]['speed_rpm']
    print(f"{result['samples']} samples, {result['windows']} windows over "
          f"{min(speed_rpm):.0f}-{max(speed_rpm):.0f} rpm")
    for cut in result['orders']:
        print(f"order {cut['order']:g}: amplitude {span(cut['amplitude'])} {result['unit']}"
              .rstrip())
    if result['skipped_samples']:
        print(f"{result['skipped_samples']} samples skipped (NaN, infinite or beyond 1e12 "
              "rad, or outside the angle's span)")
    print('files ' + ' '.join(result['files']))
    return 0


def before_fork():
    """What every bag of a campaign needs, loaded once before the workers fork rather than in
    each of them (a second or two each): the compiled tracking kernels and the plots."""
    import importlib

    from kdf_analysis.orders.batch import compile_kernels
    compile_kernels()
    importlib.import_module('kdf_analysis.plots')


def signal_request(args):
    """The signal by path (``bags.options.PathRequest``), or None for the JointState options;
    InputError for both at once."""
    request = path_request(args)
    if request is not None:
        given = [f'--{k.replace("_", "-")}' for k, v in JOINT_DEFAULTS.items()
                 if getattr(args, k) != v]
        if given:
            raise InputError(given[0], 'names a JointState signal; with --signal name it by path '
                                       '(e.g. /joint_states:velocity[crankshaft])')
    return request


def read_signal(args, request, bar):
    """(time, angle, value, what was read) of ``args.bag``: the JointState options' signal
    (of a JointState or a SampleBlock topic), or the one ``request`` names by path."""
    from kdf_analysis.bags.blocks import read_signal as read_joint_or_block_signal
    from kdf_analysis.bags.signals import order_samples
    if request is None:
        t, a, x = read_joint_or_block_signal(args.bag, args.topic, args.joint, args.field,
                                             args.angle_joint, bar.update, args.angle_from_speed)
        angle = (f"the {'velocity' if args.angle_from_speed else 'position'} of "
                 f'{shown(args.angle_joint or args.joint)}')
        return t, a, x, {'unit': UNITS[args.field], 'angle_description': angle,
                         'title': f'{args.topic} {args.joint} {args.field}'}
    samples = order_samples(args.bag, request.signal, request.angle, '--signal', bar.update)
    meta = {'topic': request.signal.topic, 'joint': None, 'field': request.signal.field,
            'angle_joint': None, 'angle_from_speed': request.angle.kind == 'speed',
            **samples.info}
    return samples.time, samples.angle, samples.value, {
        'unit': samples.info['unit'], 'angle_description': f'the angle from {request.angle.path}',
        'title': str(request.signal), 'fields': meta}


def orders_of(args, out, request, window, hop, show):
    """Tracks ``args.bag`` and writes its files into ``out``: the result of ``--json``."""
    import numpy as np

    from kdf_analysis.orders.maps import write_order_map
    from kdf_analysis.orders.tracker import track_arrays
    from kdf_sim.common.outputs import dumps, write_file
    reading = Progress('kdf orders: reading', 1, 'messages', enabled=show)
    t, a, x, meta = read_signal(args, request, reading)
    reading.close()
    map_orders = np.arange(0.5, args.map_max_order + 0.25, 0.5)
    cuts = sorted(set(float(k) for k in args.orders) | set(float(k) for k in args.cut))
    tracked = sorted(set(cuts) | set(map_orders.tolist()))
    check_work(t, a, x, window, hop, len(tracked), len(cuts))
    bar = Progress('kdf orders: tracking', len(t), 'samples', enabled=show)
    arrays = track_arrays(t, a, x, tracked, window, hop, args.window, progress=bar.update)
    bar.close()
    if not arrays['time'].size:
        raise InputError('BAG', no_windows(args, t, a, x, window, meta['angle_description']))
    result = tracks(args, len(t), arrays, tracked, window, hop)
    result.update(meta.get('fields', {}), unit=meta['unit'])
    result['skipped_samples'] = int(len(t) - np.count_nonzero(usable(t, a, x)))
    files = [out / name for name in FILES if not (args.no_plots and name.endswith('.png'))]
    if args.method == 'vold-kalman':
        files += vold_kalman_files(args, t, a, x, arrays, result, out, show)
    write_file(out / 'orders.csv', lambda stream: write_rows(result['orders'], stream))
    write_file(out / 'orders.json', lambda stream: stream.write(dumps(result)))
    write_order_map(out, arrays, tracked, map_orders, cuts, meta['unit'])
    if not args.no_plots:
        plot(args, arrays, tracked, map_orders, cuts, out, meta['title'], meta['unit'])
    result['files'] = [str(f) for f in files]
    return result


def vold_kalman_files(args, t, a, x, arrays, result, out, show):
    """--method vold-kalman: the order waveforms of --orders written into ``out``; their
    envelopes at the windows' times go into ``result``. Returns the files."""
    import numpy as np

    from kdf_analysis.orders.tracker import stretches
    from kdf_analysis.orders.vold_kalman import vold_kalman, write_vold_kalman
    t, a, x = max(stretches(t, a, x, math.inf), key=lambda part: part[0].size)
    bar = Progress('kdf orders: Vold-Kalman', len(t), 'samples', enabled=show)
    filtered = vold_kalman(t, a, x, args.orders, args.bandwidth, bar.update)
    bar.close()
    times = np.asarray(arrays['time'])
    envelopes = [np.interp(times, filtered.time, e.real) + 1j * np.interp(times, filtered.time,
                                                                          e.imag)
                 for e in filtered.envelopes]
    result['vold_kalman'] = {
        'bandwidth_hz': args.bandwidth, 'removed_orders': list(args.remove),
        'orders': [{'order': float(k), 'time_s': times.tolist(),
                    'amplitude': np.abs(e).tolist(), 'phase_rad': np.angle(e).tolist()}
                   for k, e in zip(filtered.orders, envelopes, strict=True)]}
    return [Path(f) for f in write_vold_kalman(filtered, out, args.remove)]


def check_options(args):
    """The orders, map, window, hop and method options of the command line, checked before the
    bag is read: (window, hop) in rad."""
    import numpy as np

    from kdf_analysis.orders.batch import make_plan
    for name, values in (('--orders', args.orders), ('--cut', args.cut),
                         ('--remove', args.remove)):
        if len(values) > MAX_ORDERS:
            raise InputError(name, f'at most {MAX_ORDERS} orders, got {len(values)}')
        for i, k in enumerate(values):
            in_range(f'{name}[{i}]', k, 0.0, 1000.0, low_open=True)
    if args.remove and args.method != 'vold-kalman':
        raise InputError('--remove', 'needs --method vold-kalman')
    for i, k in enumerate(args.remove):
        if float(k) not in [float(o) for o in args.orders]:
            raise InputError(f'--remove[{i}]', f'{k:g} is not one of --orders')
    in_range('--bandwidth', args.bandwidth, 0.01, 1000.0, 'Hz')
    integer('--workers', args.workers, 1, 64)
    in_range('--map-max-order', args.map_max_order, 0.5, 200.0)
    if args.window_revs is not None:
        window = in_range('--window-revs', args.window_revs, *REVS_RANGE) * REVOLUTION
    else:
        window = in_range('--window-angle', args.window_angle, *WINDOW_RANGE, 'rad')
    hop = in_range('--hop-angle', args.hop_angle, WINDOW_RANGE[0], window, 'rad')
    try:
        make_plan(np.asarray(sorted(set(args.orders) | set(args.cut) | {0.5}), dtype=float),
                  args.window, window, hop)
    except InputError as error:
        raise InputError('--window', error.message) from None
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


def no_windows(args, t, a, x, window, angle=None):
    """Why a record gave no estimate (the tracker needs a window and a hop of shaft angle
    turned forward, the stamps increasing, without a gap of more than a window); ``angle``
    says where the angle came from (default: the JointState options')."""
    import numpy as np
    keep = usable(t, a, x)
    angle = angle or (f"the {'velocity' if args.angle_from_speed else 'position'} of "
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
    need = (window + args.hop_angle) / REVOLUTION
    steps, da = np.diff(t), np.diff(a)
    restarts = int(np.count_nonzero((steps <= 0) | (da < 0) | (da > window)))
    if restarts:
        breaks = np.flatnonzero((steps <= 0) | (da < 0) | (da > window))
        starts, ends = np.r_[0, breaks + 1], np.r_[breaks, len(a) - 1]
        longest = float(np.max(a[ends] - a[starts])) / REVOLUTION
        return (f'the tracking restarts {restarts} times (a stamp not after the one before, '
                'the angle going back or jumping by more than --window-angle); the longest '
                f'stretch without a restart covers {longest:.2f} revolutions, less than a '
                f'window and a hop ({need:.2f})')
    return (f'the record covers {(a[-1] - a[0]) / REVOLUTION:.2f} revolutions, less than one '
            f'window of {window / REVOLUTION:.2f} and a hop '
            f'({need:.2f} revolutions)')


def span(values):
    """'low .. high' of the finite ``values``; the estimates that are not finite (a signal
    beyond about 1e307) are null in the JSON and empty in the CSV."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return 'not finite'
    return f'{min(finite):.4g} .. {max(finite):.4g}'


def tracks(args, samples, arrays, tracked, window, hop):
    """The result of ``kdf orders``: what was tracked, and per order of ``--orders`` its time
    (s), speed (rpm), amplitude, phase (rad) and amplitude uncertainty by window."""
    speed_rpm = (arrays['speed'] / RPM).tolist()
    times = arrays['time'].tolist()

    def cut(order):
        j = tracked.index(float(order))
        return {'order': float(order), 'time_s': times, 'speed_rpm': speed_rpm,
                'amplitude': arrays['amplitudes'][:, j].tolist(),
                'phase_rad': arrays['phases'][:, j].tolist(),
                'amplitude_uncertainty': arrays['amplitude_uncertainties'][:, j].tolist()}
    return {
        'bag': str(args.bag), 'topic': args.topic, 'joint': args.joint, 'field': args.field,
        'angle_joint': args.angle_joint or args.joint, 'angle_from_speed': args.angle_from_speed,
        'samples': int(samples), 'windows': len(times), 'method': args.method,
        'window': args.window, 'window_angle': window, 'hop_angle': hop,
        'orders': [cut(k) for k in args.orders],
        'overall_level': arrays['overall_level'].tolist(),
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


def plot(args, arrays, tracked, map_orders, cuts, out, title, unit):
    """map.png and campbell.png of the orders up to ``--map-max-order``; cuts.png of
    ``--orders`` and ``--cut``. At most PLOTTED_WINDOWS windows (evenly spread), values that
    are not finite left out."""
    import numpy as np

    from kdf_analysis.plots import campbell_plot, order_cuts_plot, order_map_plot
    count = arrays['time'].size
    plotted = np.unique(np.linspace(0, count - 1, min(count, PLOTTED_WINDOWS)).round().astype(int))
    speed_rpm = arrays['speed'][plotted] / RPM
    amplitudes = arrays['amplitudes'][plotted]
    amplitudes = np.where(np.isfinite(amplitudes), amplitudes, np.nan)
    columns = [tracked.index(k) for k in map_orders.tolist()]
    picked = [{'order': k, 'speed_rpm': speed_rpm,
               'amplitude': amplitudes[:, tracked.index(k)]} for k in cuts]
    title = shown(title, 120, quote=False)
    order_map_plot(speed_rpm, map_orders, amplitudes[:, columns], title, unit, out / 'map.png')
    campbell_plot(speed_rpm, map_orders, amplitudes[:, columns], title, unit,
                  out / 'campbell.png', line_orders=[float(k) for k in args.orders])
    order_cuts_plot(picked, title, unit, out / 'cuts.png')
