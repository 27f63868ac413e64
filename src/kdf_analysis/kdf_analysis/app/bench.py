"""``kdf bench``: the speed figures of kdf, measured on this machine."""
import os
import platform

from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError, in_range


def add_parser(commands):
    parser = commands.add_parser(
        'bench', help='measure the speed figures of kdf on this machine',
        description='Runs every benchmark and prints one table: what was measured, the figure, '
                    'the target, and a baseline measured in the same run.')
    parser.add_argument('--quick', action='store_true', help='smaller sizes (under a minute)')
    parser.add_argument('--json', action='store_true', help='print the rows as one JSON object')
    parser.add_argument('--only', metavar='NAME[,NAME]',
                        type=lambda text: [name.strip() for name in text.split(',')
                                           if name.strip()],
                        help='run only these benchmarks (names as in the table\'s groups: '
                             'transfer, table, orders, graph_processes, ...)')
    parser.add_argument('--soak', type=float, metavar='SECONDS',
                        help='instead: the graph as three processes paced at 1 kHz for SECONDS '
                             '(600 for ten minutes), with each process\'s memory growth; writes '
                             'kdf-soak.csv and kdf-soak.png')
    return parser


def main(args, ros):
    from kdf_analysis.bench import suite
    from kdf_sim.common.outputs import dumps, output_file
    from kdf_sim.ros.arguments import parse
    parse(ros)  # a bad one is named as everywhere; and none is taken:
    if ros:
        raise InputError('--ros-args', 'kdf bench runs graphs of its own (on ROS domain '
                                       'KDF_BENCH_DOMAIN, default 97) and takes no ROS arguments')
    if args.soak is not None:
        from kdf_analysis.bench.three_processes import soak
        seconds = in_range('--soak', args.soak, 5.0, 86400.0, 's')
        for name in ('kdf-soak.csv', 'kdf-soak.png'):  # written at the end: checked now
            output_file(name, '--soak')
        bar = Progress('kdf bench --soak', seconds, 's')
        try:
            rows = soak(seconds, bar.update)
        finally:
            bar.close()
    else:
        benchmarks = suite.selected(args.only)
        bar = Progress('kdf bench', len(benchmarks), 'benchmarks')
        try:
            rows = suite.run(args.quick, progress=bar.update, only=args.only)
        finally:
            bar.close()
    machine = f'{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}'
    if args.json:
        print(dumps({'machine': machine, 'quick': args.quick, 'rows': rows}))
    else:
        print(f'machine: {machine}')
        print(suite.format_rows(rows))
    return 0
