"""``kdf design --project FILE|NAME``: the KDF sized for the project's engine over its
operating map, as a Pareto front of residual main order against added inertia; writes the
front, its plots, the chosen design's lookup table and a project file with that design."""
from kdf_analysis.app.common import (
    add_project,
    add_scheduler_option,
    emit,
    on_scheduler,
    project_of,
)
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError, integer

FILES = ('front.json', 'front.csv', 'front.png', 'compensated_map.png')
TABLE_SPEEDS = 30  # the designed KDF's table: speeds over the map's range, loads 0 .. 1
TABLE_LOADS = 11


def add_parser(commands):
    parser = commands.add_parser(
        'design', help="size the KDF for a project's engine (Pareto front, NSGA-II)",
        description="Chooses the mechanism (flywheel inertia, crank radius, rod length, planet "
                    'and carrier radii at the main order, eccentricity travel) within the '
                    "project's design.bounds, over its design.map, for the least weighted "
                    'residual main order and the least added inertia. Writes front.json, '
                    'front.csv, front.png, compensated_map.png, the chosen design\'s table and '
                    'a project file with it into --out.')
    add_project(parser, 'the engine, the map and the bounds (design section), the base masses')
    parser.add_argument('--out', default='kdf-design', help='folder (default kdf-design)')
    parser.add_argument('--workers', type=int, default=2,
                        help='processes, or with --scheduler the tasks a generation is split '
                             'into (default 2)')
    add_scheduler_option(parser)
    parser.add_argument('--seed', type=int, help='of the optimiser (default design.seed)')
    parser.add_argument('--population', type=int, help='NSGA-II population (design.population)')
    parser.add_argument('--generations', type=int,
                        help='NSGA-II generations (default design.generations)')
    parser.add_argument('--json', action='store_true', help='print the result as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def problem(project, args):
    """(map, bounds, base design, seed, population, generations) of the project and options."""
    from dataclasses import fields

    import numpy as np

    from kdf_control.scheduling.sizing import OperatingMap, SizingBounds
    from kdf_sim.models.designs import builtin_design
    d = project.project.design
    weight = None if d.map.weight is None else np.array(d.map.weight, dtype=float)
    operating_map = OperatingMap(np.array(d.map.speed_rpm), np.array(d.map.load), weight)
    given = {f.name: getattr(d.bounds, f.name) for f in fields(SizingBounds)
             if getattr(d.bounds, f.name) is not None}
    bounds = SizingBounds(**{k: tuple(v) if isinstance(v, list) else v
                             for k, v in given.items()})
    base = project.design() or builtin_design('i3_1l0_turbo')
    seed = d.seed if args.seed is None else integer('--seed', args.seed, 0, 2 ** 32 - 1)
    population = (d.population if args.population is None
                  else integer('--population', args.population, 4, 10000))
    generations = (d.generations if args.generations is None
                   else integer('--generations', args.generations, 1, 100000))
    return operating_map, bounds, base, seed, population, generations


def drivetrain_of(project):
    """What the sizing's irregularity and stability checks need of the project's KDF
    drivetrain: the inertia on the crankshaft beside the mechanism (the crankshaft, all of a
    lumped one, and the carrier), and its first mode's spring: the clutch damper and the
    driveline in series, with the clutch's damping."""
    d = project.clutch('kdf')
    crankshaft = project.crankshaft()
    inertia = d.crankshaft if crankshaft is None else sum(crankshaft.inertias)
    stiffness = 1.0 / (1.0 / d.clutch_stiffness + 1.0 / d.driveline_stiffness)
    return {'crank_inertia': inertia + d.kdf_carrier, 'driveline_stiffness': stiffness,
            'driveline_damping': d.clutch_damping}


def main(args, ros):
    from kdf_sim.common.outputs import output_file, output_folder
    project = project_of(args)
    if project is None:
        raise InputError('--project', 'is required: the project whose engine the KDF is for')
    workers = integer('--workers', args.workers, 1, 64)
    operating_map, bounds, base, seed, population, generations = problem(project, args)
    out = output_folder(args.out, '--out')
    paths = {name: output_file(out / name, '--out') for name in FILES}
    designed = f'{project.name}_designed'
    paths['project'] = output_file(out / f'{designed}.yaml', '--out')
    paths['table'] = output_file(out / f'{designed}_table.yaml', '--out')
    engine = project.engine()
    from kdf_control.scheduling.sizing import size_kdf
    bar = Progress('kdf design', population * (generations + 1), 'designs',
                   enabled=not args.no_progress)
    with on_scheduler(args):
        try:
            front = size_kdf(engine, base, operating_map, bounds, workers, seed, bar.update,
                             population=population, generations=generations,
                             **drivetrain_of(project))
        finally:
            bar.close()
        chosen = front.points[front.chosen].design
        from dataclasses import replace
        chosen = replace(chosen, engine=designed)
        write_outputs(project, front, chosen, engine, operating_map, paths, workers,
                      not args.no_progress)
    emit(result(project, front, paths), args.json)
    return 0


def write_outputs(project, front, chosen, engine, operating_map, paths, workers, progress):
    """The front (JSON, CSV, PNG), the compensated map, the chosen design's table and the
    project file with it."""
    import numpy as np

    from kdf_analysis.app.design_files import designed_project, write_front
    from kdf_analysis.sizing_plots import compensated_map_plot, front_plot
    from kdf_control.scheduling.sizing import map_residuals
    from kdf_control.scheduling.table import build_table, write_table
    write_front(front, paths['front.json'], paths['front.csv'])
    front_plot(front, paths['front.png'])
    amplitude, residual = map_residuals(engine, chosen, operating_map)
    compensated_map_plot(amplitude, residual, operating_map.speed_rpm, operating_map.load,
                         paths['compensated_map.png'])
    speeds = np.linspace(operating_map.speed_rpm[0], operating_map.speed_rpm[-1], TABLE_SPEEDS)
    bar = Progress('kdf design: table', TABLE_SPEEDS, 'speeds', enabled=progress)
    try:
        table = build_table(chosen, speeds, np.linspace(0.0, 1.0, TABLE_LOADS), workers=workers,
                            progress=bar.update, engine=engine)
    finally:
        bar.close()
    write_table(table, paths['table'])
    designed_project(project, chosen, paths['table'].name, paths['project'])


def result(project, front, paths):
    """The summary printed: the chosen design and the built-in (base) one, and the files."""
    def figures(point):
        if point is None:
            return None
        g, m = point.design.geometry, point.design.masses
        return {'residual_nm': point.residual, 'added_inertia_kg_m2': point.added_inertia,
                'max_irregularity': point.max_irregularity,
                'flywheel_kg_m2': m.flywheel, 'crank_radius_m': g.crank_radius,
                'rod_length_m': g.rod_length, 'r_pg_m': g.r_pg, 'r_cg_m': g.r_cg,
                'eccentricity_max_m': point.design.eccentricity_max,
                'max_rod_force_n': point.max_rod_force,
                'max_drive_torque_nm': point.max_drive_torque}

    return {'project': project.name, 'front_points': len(front.points),
            'evaluations': front.evaluations, 'seconds': front.seconds,
            'engine_residual_nm': front.engine_residual,
            'chosen': figures(front.points[front.chosen]), 'baseline': figures(front.baseline),
            'files': {k: str(v) for k, v in paths.items()}}
