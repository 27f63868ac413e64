"""``kdf orders BAG``: offline order tracking of a recorded bag (any rosbag2 with
sensor_msgs/JointState)."""
import csv
import json
from pathlib import Path

from kdf_sim.common.progress import Progress
from kdf_sim.common.units import CYCLE, REVOLUTION, RPM
from kdf_sim.common.validation import InputError, in_range

UNITS = {'position': 'rad', 'velocity': 'rad/s', 'effort': 'N m'}
FILES = ('orders.csv', 'orders.json', 'map.png', 'campbell.png', 'cuts.png')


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
                        help='orders (default 1.5 3)')
    parser.add_argument('--window-angle', type=float, default=CYCLE,
                        help='window in shaft angle (rad; default 4 pi, one four-stroke cycle)')
    parser.add_argument('--hop-angle', type=float, default=REVOLUTION,
                        help='shaft angle between windows (rad; default 2 pi)')
    parser.add_argument('--map-max-order', type=float, default=12.0,
                        help='highest order of the map (default 12)')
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
    for i, k in enumerate(args.orders):
        in_range(f'--orders[{i}]', k, 0.0, 1000.0, low_open=True)
    max_order = in_range('--map-max-order', args.map_max_order, 0.5, 200.0)
    reading = Progress('kdf orders: reading', 1, 'messages', enabled=not args.no_progress)
    t, a, x = read_joint_signal(args.bag, args.topic, args.joint, args.field, args.angle_joint,
                                reading.update, args.angle_from_speed)
    reading.close()
    map_orders = np.arange(0.5, max_order + 0.25, 0.5)
    tracked = sorted(set(float(k) for k in args.orders) | set(map_orders.tolist()))
    bar = Progress('kdf orders: tracking', len(t), 'samples', enabled=not args.no_progress)
    estimates = track(t, a, x, tracked, args.window_angle, args.hop_angle, progress=bar.update)
    bar.close()
    if not estimates:
        raise InputError('BAG', f'the record covers {(a[-1] - a[0]) / REVOLUTION:.2f} '
                                f'revolutions, less than one window of '
                                f'{args.window_angle / REVOLUTION:.2f}')
    result = tracks(args, len(t), estimates, tracked)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(result['orders'], out / 'orders.csv')
    (out / 'orders.json').write_text(json.dumps(result))
    plot(args, estimates, tracked, map_orders, result['orders'], out)
    result['files'] = [str(out / name) for name in FILES]
    if args.json:
        print(json.dumps(result))
    else:
        speed_rpm = result['orders'][0]['speed_rpm']
        print(f"{result['samples']} samples, {result['windows']} windows over "
              f"{min(speed_rpm):.0f}-{max(speed_rpm):.0f} rpm")
        for cut in result['orders']:
            print(f"order {cut['order']:g}: amplitude {min(cut['amplitude']):.4g} .. "
                  f"{max(cut['amplitude']):.4g} {UNITS[args.field]}")
        print('files ' + ' '.join(result['files']))
    return 0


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
    """orders.csv: one row per order and window."""
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['order', 'time_s', 'speed_rpm', 'amplitude', 'phase_rad',
                         'amplitude_uncertainty'])
        for cut in cuts:
            for row in zip(cut['time_s'], cut['speed_rpm'], cut['amplitude'], cut['phase_rad'],
                           cut['amplitude_uncertainty'], strict=True):
                writer.writerow([cut['order'], *row])


def plot(args, estimates, tracked, map_orders, cuts, out):
    """map.png and campbell.png of the orders up to ``--map-max-order``; cuts.png of
    ``--orders``."""
    import numpy as np

    from kdf_analysis.plots import campbell_plot, order_cuts_plot, order_map_plot
    speed_rpm = np.array(cuts[0]['speed_rpm'])
    columns = [tracked.index(k) for k in map_orders.tolist()]
    amplitudes = np.array([[e.amplitudes[j] for j in columns] for e in estimates])
    title, unit = f'{args.topic} {args.joint} {args.field}', UNITS[args.field]
    order_map_plot(speed_rpm, map_orders, amplitudes, title, unit, out / 'map.png')
    campbell_plot(speed_rpm, map_orders, amplitudes, title, unit, out / 'campbell.png',
                  line_orders=[float(k) for k in args.orders])
    order_cuts_plot(cuts, title, unit, out / 'cuts.png')
