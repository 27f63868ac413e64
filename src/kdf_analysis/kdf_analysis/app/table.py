"""``kdf table``: the lookup tables e(speed, load) and beta(speed, load) the controller reads."""
from pathlib import Path

from kdf_analysis.app.common import design_from, emit
from kdf_sim.common.config import check_sections, load_config, section
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError, in_range


def add_parser(commands):
    parser = commands.add_parser(
        'table', help='lookup tables e(speed, load) and beta(speed, load) for the controller',
        description='Synthesises eccentricity and phase over a grid of speed and load for a fixed '
                    'mechanism, writes the table the controller reads (YAML) and a PNG of the '
                    'maps.')
    parser.add_argument('--config', metavar='FILE', help='YAML file with a table: section')
    parser.add_argument('--design', metavar='ENGINE',
                        help='built-in design (by engine name); default i3_1l0_turbo')
    parser.add_argument('--output', metavar='FILE.yaml', default='kdf_table.yaml',
                        help='table file to write (default kdf_table.yaml)')
    parser.add_argument('--plot', metavar='FILE.png',
                        help='maps to write (default: the output name with .png)')
    parser.add_argument('--workers', type=int, help='processes (default 2)')
    parser.add_argument('--json', action='store_true', help='print a summary as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def axis(spec, field, default):
    """An axis of the table section: a list of values, or {start, stop, count}."""
    import numpy as np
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


def main(args, ros):
    from kdf_control.scheduling.table import build_table, write_table
    config = load_config(args.config) if args.config else {}
    check_sections(config, {'table'})
    spec = section(config, 'table', {'design', 'overrides', 'speed_rpm', 'load', 'points',
                                     'workers'})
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
