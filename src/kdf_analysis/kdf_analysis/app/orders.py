"""``kdf orders BAG``: offline order tracking of a recorded bag (pure; no rclpy)."""
import csv
import json
import math
from pathlib import Path

import numpy as np

from kdf_analysis.bags.reader import read_joint_signal
from kdf_analysis.orders.tracker import track
from kdf_sim.common.progress import Progress
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, in_range


def orders(args):
    for i, k in enumerate(args.orders):
        in_range(f'--orders[{i}]', k, 0.0, 1000.0, low_open=True)
    max_order = in_range('--map-max-order', args.map_max_order, 0.5, 200.0)
    reading = Progress('kdf orders: reading', 1, 'messages', enabled=not args.no_progress)
    t, a, x = read_joint_signal(args.bag, args.topic, args.joint, args.field, args.angle_joint, reading.update,
                                args.angle_from_speed)
    reading.close()
    map_orders = np.arange(0.5, max_order + 0.25, 0.5)
    tracked = sorted(set(float(k) for k in args.orders) | set(map_orders.tolist()))
    bar = Progress('kdf orders: tracking', len(t), 'samples', enabled=not args.no_progress)
    estimates = track(t, a, x, tracked, args.window_angle, args.hop_angle, progress=bar.update)
    bar.close()
    if not estimates:
        raise InputError('BAG', f'the record covers {(a[-1] - a[0]) / (2 * math.pi):.2f} revolutions, '
                                f'less than one window of {args.window_angle / (2 * math.pi):.2f}')
    speed_rpm = [e.speed / RPM for e in estimates]
    index = {k: tracked.index(k) for k in tracked}
    result = {
        'bag': str(args.bag), 'topic': args.topic, 'joint': args.joint, 'field': args.field,
        'angle_joint': args.angle_joint or args.joint, 'angle_from_speed': args.angle_from_speed,
        'samples': int(len(t)), 'windows': len(estimates),
        'window_angle': args.window_angle, 'hop_angle': args.hop_angle,
        'orders': [{'order': float(k), 'time_s': [e.time for e in estimates], 'speed_rpm': speed_rpm,
                    'amplitude': [float(e.amplitudes[index[float(k)]]) for e in estimates],
                    'phase_rad': [float(e.phases[index[float(k)]]) for e in estimates],
                    'amplitude_uncertainty': [float(e.amplitude_uncertainties[index[float(k)]]) for e in estimates]}
                   for k in args.orders],
        'overall_level': [e.overall_level for e in estimates],
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / 'orders.csv', 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['order', 'time_s', 'speed_rpm', 'amplitude', 'phase_rad', 'amplitude_uncertainty'])
        for cut in result['orders']:
            for row in zip(cut['time_s'], cut['speed_rpm'], cut['amplitude'], cut['phase_rad'],
                           cut['amplitude_uncertainty']):
                writer.writerow([cut['order'], *row])
    (out / 'orders.json').write_text(json.dumps(result))
    from kdf_analysis.plots import campbell_plot, order_cuts_plot, order_map_plot
    unit = {'position': 'rad', 'velocity': 'rad/s', 'effort': 'N m'}[args.field]
    amplitudes = np.array([[e.amplitudes[index[k]] for k in map_orders.tolist()] for e in estimates])
    order_map_plot(np.array(speed_rpm), map_orders, amplitudes, f'{args.topic} {args.joint} {args.field}', unit,
                   out / 'map.png')
    campbell_plot(np.array(speed_rpm), map_orders, amplitudes, f'{args.topic} {args.joint} {args.field}', unit,
                  out / 'campbell.png', line_orders=[float(k) for k in args.orders])
    order_cuts_plot(result['orders'], f'{args.topic} {args.joint} {args.field}', unit, out / 'cuts.png')
    result['files'] = [str(out / name) for name in ('orders.csv', 'orders.json', 'map.png', 'campbell.png',
                                                    'cuts.png')]
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{result['samples']} samples, {result['windows']} windows over "
              f"{min(speed_rpm):.0f}-{max(speed_rpm):.0f} rpm")
        for cut in result['orders']:
            print(f"order {cut['order']:g}: amplitude {min(cut['amplitude']):.4g} .. {max(cut['amplitude']):.4g} {unit}")
        print('files ' + ' '.join(result['files']))
    return 0
