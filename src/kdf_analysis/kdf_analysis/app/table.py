"""``kdf table``: the lookup tables e(speed, load) and beta(speed, load) the controller reads."""
from kdf_analysis.app.common import (
    add_project,
    add_scheduler_option,
    design_from,
    emit,
    on_scheduler,
    project_of,
)
from kdf_sim.common.config import check_sections, load_config, section
from kdf_sim.common.outputs import output_file
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError, finite, integer


def add_parser(commands):
    parser = commands.add_parser(
        'table', help='lookup tables e(speed, load) and beta(speed, load) for the controller',
        description='Synthesises eccentricity and phase over a grid of speed and load for a fixed '
                    'mechanism, writes the table the controller reads (YAML) and a PNG of the '
                    'maps.')
    parser.add_argument('--config', metavar='FILE', help='YAML file with a table: section')
    parser.add_argument('--design', metavar='ENGINE',
                        help='built-in design (by engine name); default i3_1l0_turbo')
    add_project(parser, 'the engine and the KDF of its kdf section (instead of --design)')
    parser.add_argument('--output', metavar='FILE.yaml', default='kdf_table.yaml',
                        help='table file to write (default kdf_table.yaml)')
    parser.add_argument('--plot', metavar='FILE.png',
                        help='maps to write (default: the output name with .png)')
    parser.add_argument('--workers', type=int, help='processes (default 2)')
    add_scheduler_option(parser)
    parser.add_argument('--json', action='store_true', help='print a summary as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def axis(spec, field, default):
    """An axis of the table section: a list of values, or {start, stop, count}."""
    import numpy as np
    value = spec.get(field, default)
    where = f'table.{field}'
    if isinstance(value, dict):
        extra = set(value) - {'start', 'stop', 'count'}
        if extra or len(value) != 3:
            raise InputError(where, 'must be a list of values or {start, stop, count}')
        count = integer(f'{where}.count', value['count'], 2, 10000)
        return np.linspace(finite(f'{where}.start', value['start']),
                           finite(f'{where}.stop', value['stop']), count)
    if not isinstance(value, list):
        raise InputError(where, 'must be a list of values or {start, stop, count}')
    if value and isinstance(value[0], list):
        raise InputError(where, 'must be a list of numbers, not of lists')
    return np.asarray([finite(f'{where}[{i}]', v) for i, v in enumerate(value)], dtype=float)


def outputs(args):
    """The table's and the plot's paths, checked before any work (--output, --plot)."""
    from pathlib import Path
    output = output_file(args.output, '--output')
    plot = args.plot or str(Path(args.output).with_suffix('.png'))
    if same_file(output_file(plot, '--plot'), output):
        raise InputError('--plot', f'{plot} is the table file itself (--output)')
    return output, plot


def same_file(a, b):
    """Whether the paths ``a`` and ``b`` name one regular file (two outputs may both go to a
    device such as /dev/null)."""
    return a.resolve() == b.resolve() and not (a.is_char_device() or a.is_fifo())


def main(args, ros):
    from kdf_control.scheduling.table import build_table, check_size, write_table
    config = load_config(args.config) if args.config else {}
    check_sections(config, {'table'})
    spec = section(config, 'table', {'design', 'overrides', 'speed_rpm', 'load', 'points',
                                     'workers'})
    if args.design:
        spec = {**spec, 'design': args.design}
    project = project_of(args)
    engine = None
    if project is not None:
        if 'design' in spec:
            raise InputError('--project', 'gives the design: leave out --design and '
                                          'table.design')
        design, engine = project.design(), project.engine()
        if design is None:
            raise InputError('--project', f'{project.name} has no kdf section: size one with '
                                          'kdf design')
        design = design.with_parameters(**spec.get('overrides', {}))
    else:
        design = design_from(spec, 'table', 'i3_1l0_turbo')
    speeds = axis(spec, 'speed_rpm', {'start': 600.0, 'stop': 4000.0, 'count': 30})
    loads = axis(spec, 'load', {'start': 0.0, 'stop': 1.0, 'count': 11})
    if args.workers is not None:
        workers = integer('--workers', args.workers, 1, 64)
    else:
        workers = integer('table.workers', spec.get('workers', 2), 1, 64)
    points = integer('table.points', spec.get('points', 360), 16, 10 ** 5)
    try:
        check_size(len(speeds), len(loads), points)
    except InputError as error:
        raise error.within('', 'table') from None
    output, plot = outputs(args)
    from kdf_analysis.plots import table_plot
    with on_scheduler(args):
        bar = Progress('kdf table', len(speeds), 'speeds', enabled=not args.no_progress)
        try:
            result = build_table(design, speeds, loads, points, workers, progress=bar.update,
                                 engine=engine)
        except InputError as error:
            raise error.within('', 'table') from None
        finally:
            bar.close()
    write_table(result, output)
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
