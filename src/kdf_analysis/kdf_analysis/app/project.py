"""``kdf project``: the project files of a user's powertrain: list the built-ins, show one
(the way to start your own), check a file (with a one-screen summary), print the JSON Schema
an editor checks a file with."""
import re
import sys

SPEEDS_RPM = (1000.0, 2000.0, 3000.0)  # the summary's operating points, at full load


def add_parser(commands):
    parser = commands.add_parser(
        'project', help='project files: list, show, check, schema',
        description='A project file (YAML) describes a powertrain: engine, crankshaft, flywheel '
                    'devices, KDF mechanism, driveline and load, rig, lookup table. Every '
                    'command that models a powertrain takes one with --project FILE|NAME.')
    actions = parser.add_subparsers(dest='action', required=True, metavar='ACTION',
                                    parser_class=type(parser))
    actions.add_parser('list', help='the built-in projects')
    show = actions.add_parser('show', help="print a built-in project's file (relative data "
                                           'paths made absolute): the way to start your own')
    show.add_argument('name', metavar='NAME')
    check = actions.add_parser('check', help='check a project file and summarise it')
    check.add_argument('project', metavar='FILE|NAME')
    check.add_argument('--json', action='store_true', help='print the summary as one JSON object')
    actions.add_parser('schema', help='print the JSON Schema of project files')
    return parser


def main(args, ros):
    from kdf_sim.project import builtins
    if args.action == 'list':
        for name in builtins.names():
            print(f'{name:24} {builtins.load_project(name).project.description.strip()[:70]}')
        return 0
    if args.action == 'show':
        print(shown_file(builtins.builtin_path(args.name)), end='')
        return 0
    if args.action == 'schema':
        import json

        from kdf_sim.project.schema import Project
        schema = Project.model_json_schema()
        schema['$schema'] = 'https://json-schema.org/draft/2020-12/schema'
        schema['title'] = 'kdf project file'
        print(json.dumps(schema, indent=1))
        return 0
    summary = check_summary(builtins.load_project(args.project))
    if args.json:
        from kdf_sim.common.outputs import dumps
        print(dumps(summary))
    else:
        print_summary(summary)
    return 0


FILE_LINE = re.compile(r'^(\s*(?:-\s*)?(?:[\w]+:\s*\{[^}]*?)?\bfile:\s*)([^,}\s#]+)', re.M)


def shown_file(path):
    """The text of the project file ``path`` with its relative data paths made absolute, so
    that a copy elsewhere still finds them."""
    folder = path.resolve().parent

    def absolute(match):
        target = match.group(2)
        if target.startswith('/'):
            return match.group(0)
        return match.group(1) + str((folder / target).resolve())

    return FILE_LINE.sub(absolute, path.read_text(encoding='utf-8'))


def check_summary(loaded):
    """The one-screen summary of a checked project: engine, orders and torques, device,
    eigenfrequencies of the fitted drivetrain."""
    import numpy as np

    from kdf_sim.common.units import RPM
    from kdf_sim.models.engine import harmonic_analysis
    engine = loaded.engine()
    p = loaded.project
    points = []
    for n in SPEEDS_RPM:
        _, orders, amplitudes, _ = harmonic_analysis(lambda a, w=n * RPM: engine.torque(a, w, 1.0),
                                                     max_order=2 * engine.main_order)
        main = float(amplitudes[np.argmin(np.abs(orders - engine.main_order))])
        points.append({'speed_rpm': n, 'load': 1.0, 'mean_torque_nm': engine.mean_torque(n * RPM),
                       'main_order_torque_nm': main})
    design = loaded.design()
    crankshaft = loaded.crankshaft()
    summary = {
        'project': p.name, 'source': loaded.source, 'cylinders': engine.cylinders,
        'firing_order': list(engine.firing_order),
        'firing_angles_deg': [float(np.degrees(a)) for a in engine.firing_angles],
        'displacement_l': engine.cylinder.displacement * engine.cylinders * 1e3,
        'excitation': (p.engine.pressure or p.engine.torque).model,
        'main_order': engine.main_order, 'operating_points': points,
        'crankshaft': 'rigid' if crankshaft is None else f'lumped, {len(crankshaft.names)} nodes',
        'device': p.device.fitted, 'load': loaded.load_side,
        'kdf': None if design is None else {
            'ratio': design.geometry.ratio, 'flywheel_kg_m2': design.masses.flywheel,
            'eccentricity_max_m': design.eccentricity_max},
        'table': None if p.table is None else str(loaded.table_path()),
        'eigenfrequencies_hz': eigenfrequencies(loaded, engine, design, crankshaft)[:4],
    }
    return summary


def eigenfrequencies(loaded, engine, design, crankshaft):
    """The first eigenfrequencies (Hz) of the fitted drivetrain, linearised at rest."""
    from kdf_sim.common.units import RPM
    from kdf_sim.dynamics.drivetrain import build_crankshaft_chain, build_drivetrain
    from kdf_sim.dynamics.modes import linear_modes
    device = loaded.project.device.fitted
    if device == 'none':
        model = build_crankshaft_chain(engine, crankshaft, 1000 * RPM)
    else:
        model = build_drivetrain(engine, device, design, loaded.clutch(device),
                                 loaded.load_side, crankshaft=crankshaft)
    return [float(f) for f in linear_modes(model)[0]]


def print_summary(s):
    print(f"project {s['project']} ({s['source']})")
    angles = ', '.join(f'{a:g}' for a in s['firing_angles_deg'])
    print(f"engine: {s['cylinders']} cylinders, {s['displacement_l']:.2f} l, firing order "
          f"{'-'.join(map(str, s['firing_order']))} at {angles} deg, {s['excitation']}")
    print(f"main order {s['main_order']:g}")
    for point in s['operating_points']:
        print(f"  {point['speed_rpm']:5.0f} rpm full load: mean {point['mean_torque_nm']:7.1f} "
              f"N m, main order {point['main_order_torque_nm']:7.1f} N m")
    print(f"crankshaft {s['crankshaft']}; device {s['device']}; load {s['load']}")
    if s['kdf']:
        k = s['kdf']
        print(f"kdf: ratio {k['ratio']:g}, flywheel {k['flywheel_kg_m2']:g} kg m^2, "
              f"eccentricity up to {k['eccentricity_max_m'] * 1e3:g} mm")
    if s['table']:
        print(f"table {s['table']}")
    print('eigenfrequencies_hz ' + ', '.join(f'{f:.1f}' for f in s['eigenfrequencies_hz']))
    sys.stdout.flush()
