"""``kdf sweep``: the paper's Fig. 6, main-order vibration over speed for KDF, DMF and SMF (or,
with ``--device none``, the vibratory torques of the 6-cylinder's crankshaft)."""
from kdf_analysis.app.common import add_project, add_scheduler_option, on_scheduler, project_of
from kdf_analysis.app.table import same_file
from kdf_sim.common.outputs import output_file
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError, in_range, integer

# The work a sweep may ask for: steady states (speeds x devices x loads; 35 x 5 x 2 take 8 s,
# this bound about four minutes on two cores).
MAX_STEADY_STATES = 10_000


def add_parser(commands):
    parser = commands.add_parser(
        'sweep', help="the paper's Fig. 6: main-order vibration over speed for KDF, DMF and SMF",
        description='Steady states over speed at each load for the KDF with fixed eccentricity '
                    '(e_max) and with eccentricity and phase from the lookup table, the DMF and '
                    'the single mass flywheel; with --engine mendes2008_6cyl --device none, the '
                    'vibratory torques of its crankshaft.')
    parser.add_argument('--engine', default='i3_1l0_turbo',
                        help='built-in engine (default i3_1l0_turbo)')
    add_project(parser, 'its engine, KDF, devices, driveline and crankshaft (instead of '
                        '--engine)')
    parser.add_argument('--device', action='append',
                        help='kdf_fixed, kdf_scheduled, dmf, smf, dmf_cpva (repeat; default all), '
                             'or none (the crankshaft check of a lumped crankshaft: '
                             'mendes2008_6cyl or a project\'s)')
    parser.add_argument('--load', action='append', type=float,
                        help='load 0..1 (repeat; default 1.0 and 0.5)')
    parser.add_argument('--speed-rpm', nargs=3, type=float, metavar=('START', 'STOP', 'COUNT'),
                        help='speed grid (default 800 4000 35; 1000 2550 63 for --device none, '
                             'refined around each resonance peak to 5 rpm)')
    parser.add_argument('--steady', choices=('harmonic', 'time'),
                        help='--device none: the periodic steady state by harmonic balance '
                             '(default) or by integrating cycles (slow; the check of the other)')
    parser.add_argument('--damping', choices=('loss-factor-per-harmonic', 'frozen'),
                        help="--device none: the shafts' loss factor at each harmonic's "
                             'frequency (default, as published) or frozen at the main order\'s '
                             '(what the time domain can do)')
    parser.add_argument('--inertia-convention', choices=('mean-included', 'added'),
                        help="--device none: the throws' inertias include the mean inertia of "
                             'the oscillating masses (default, as published) or it is added')
    parser.add_argument('--table', metavar='FILE.yaml',
                        help='lookup table from kdf table (default: built for the engine\'s '
                             'design)')
    parser.add_argument('--workers', type=int, default=2, help='processes (default 2)')
    add_scheduler_option(parser)
    parser.add_argument('--plot', metavar='FILE.png', default='kdf_sweep.png',
                        help='plot (default kdf_sweep.png)')
    parser.add_argument('--campbell', metavar='FILE.png', default='kdf_campbell.png',
                        help='Campbell diagram of the models\' eigenfrequencies and the engine '
                             'orders (default kdf_campbell.png)')
    parser.add_argument('--json', action='store_true', help='print the curves as one JSON object')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def speed_grid(args, chain):
    """The speeds (rpm) of ``--speed-rpm`` or the default grid; ``chain``: the crankshaft
    check (``--device none``)."""
    from kdf_sim.dynamics.sweep import rpm_grid
    start, stop, count = args.speed_rpm or ((1000.0, 2550.0, 63) if chain
                                            else (800.0, 4000.0, 35))
    in_range('--speed-rpm START', start, 0.0, 20000.0, 'rpm', low_open=True)
    in_range('--speed-rpm STOP', stop, start, 20000.0, 'rpm', low_open=True)
    return rpm_grid(start, stop, integer('--speed-rpm COUNT', count, 2, 1000))


def check_work(speeds, devices, loads):
    """InputError unless the sweep's steady states are within MAX_STEADY_STATES."""
    work = len(speeds) * len(devices) * len(loads)
    if work > MAX_STEADY_STATES:
        raise InputError('--load, --device, --speed-rpm',
                         f'{len(loads)} loads x {len(devices)} devices x {len(speeds)} speeds = '
                         f'{work} steady states; at most {MAX_STEADY_STATES}')


def check_chain_options(args, chain):
    """The crankshaft check's options only with it."""
    if not chain:
        for option, value in (('--steady', args.steady), ('--damping', args.damping),
                              ('--inertia-convention', args.inertia_convention)):
            if value is not None:
                raise InputError(option, 'is an option of the crankshaft check (--device none)')


def powertrain_of(args, project):
    """The sweep's powertrain: the project's (its drivelines per device and crankshaft), else
    the built-in engine of ``--engine`` with its design."""
    from kdf_sim.dynamics.sweep import Powertrain
    if project is None:
        return Powertrain.builtin(args.engine)
    design = project.design()
    if design is None:
        raise InputError('--project', f'{project.name} has no kdf section: size one with '
                                      'kdf design')
    drivelines = {device: project.clutch(device) for device in ('smf', 'dmf', 'dmf_cpva', 'kdf')}
    return Powertrain(project.name, project.engine(), design, drivelines, project.crankshaft())


def chain_of(args, project):
    """(engine, name, crankshaft) of the crankshaft check, in the inertia convention of the
    options (default: the crankshaft's own)."""
    from dataclasses import replace

    from kdf_sim.models.crankshaft import MENDES_CRANKSHAFT
    from kdf_sim.models.engines import builtin_engine
    if project is None:
        if args.engine != 'mendes2008_6cyl':
            raise InputError('--engine', '--device none is the crankshaft check of a lumped '
                                         'crankshaft: mendes2008_6cyl or a --project with one, '
                                         f'not {args.engine}')
        engine, name, crankshaft = builtin_engine(args.engine), args.engine, MENDES_CRANKSHAFT
    else:
        engine, name, crankshaft = project.engine(), project.name, project.crankshaft()
        if crankshaft is None:
            raise InputError('--project', f'{project.name} has a rigid crankshaft: the '
                                          'crankshaft check (--device none) needs a lumped one')
    if args.inertia_convention is not None:
        crankshaft = replace(crankshaft,
                             inertias_include_masses=args.inertia_convention != 'added')
    return engine, name, crankshaft


def check_outputs(args):
    """--plot and --campbell, checked before any work: two files that can be written."""
    plot = output_file(args.plot, '--plot')
    if same_file(output_file(args.campbell, '--campbell'), plot):
        raise InputError('--campbell', f'{args.campbell} is the --plot file itself')


def main(args, ros):
    from kdf_analysis.plots import campbell_plot, chain_plot, sweep_plot
    from kdf_sim.common.outputs import dumps
    from kdf_sim.dynamics import sweep
    project = project_of(args)
    if project is not None and args.engine != 'i3_1l0_turbo':
        raise InputError('--engine', 'comes from --project: give one of the two')
    devices = args.device or list(sweep.DEVICES)
    chain = devices == ['none']
    loads = args.load or ([1.0] if chain else [1.0, 0.5])
    for i, load in enumerate(loads):
        in_range(f'--load[{i}]', load, 0.0, 1.0)
    if chain and len(loads) > 1:
        raise InputError('--load', 'the crankshaft check (--device none) takes one load')
    workers = integer('--workers', args.workers, 1, 64)
    if not chain and 'none' in devices:
        raise InputError('--device', 'none (the crankshaft check) runs alone')
    speeds = speed_grid(args, chain)
    check_chain_options(args, chain)
    check_work(speeds, devices, loads)
    check_outputs(args)
    bar = Progress('kdf sweep', 1, 'runs', enabled=not args.no_progress)
    try:
        with on_scheduler(args):
            if chain:
                engine, name, crankshaft = chain_of(args, project)
                result = sweep.chain_sweep(engine, crankshaft, speeds, loads[0], workers,
                                           bar.update, method=args.steady or 'harmonic',
                                           damping=args.damping or sweep.DAMPING[0])
                result['engine'] = name
            else:
                powertrain = powertrain_of(args, project)
                engine, name = powertrain.engine, powertrain.name
                lookup = table_lookup(args, speeds, workers, powertrain, project)
                result = sweep.sweep(powertrain, speeds, loads, lookup, devices, workers,
                                     bar.update)
                result['shape'] = sweep.shape_checks(result)
    finally:
        bar.close()
    (chain_plot if chain else sweep_plot)(result, args.plot)
    result['plot'] = args.plot
    order = engine.main_order
    campbell_plot([], [], [], f'{name}, linear modes of the models', '-', args.campbell,
                  line_orders=[order * m for m in (1, 2, 3, 4)],
                  modes=sweep.campbell_modes(result))
    result['campbell'] = args.campbell
    if args.json:
        print(dumps(result))
    else:
        print_result(result, chain, args)
    return 0


def table_lookup(args, speeds, workers, powertrain, project):
    """The lookup table of ``--table`` (else the project's), or one built for the powertrain's
    design over ``speeds``."""
    from kdf_control.scheduling.lookup import Lookup
    from kdf_control.scheduling.table import design_lookup
    path = args.table or (project.table_path() if project is not None else None)
    if path:
        return Lookup.from_file(path)
    return design_lookup(powertrain.design, speeds[0], speeds[-1], workers,
                         engine=powertrain.engine)


def print_result(result, chain, args):
    """The lines of a sweep (or of the crankshaft check) and the files written."""
    if chain:
        frequencies = ', '.join(f'{f:.1f}' for f in result['eigenfrequencies_hz'])
        print(f"eigenfrequencies_hz {frequencies}")
        for shaft in result['shafts']:
            print(f"{shaft['name']:15} vibratory torque (sum of orders) max "
                  f"{shaft['peak_torque_nm']:8.0f} N m at {shaft['peak_speed_rpm']:6.0f} rpm, "
                  f"half peak to peak max {max(shaft['half_peak_to_peak_nm']):8.0f} N m")
    else:
        for entry in result['loads']:
            print(f"load {entry['load']:.2f}: full compensation at "
                  f"{entry['full_compensation_speed_rpm']:.0f} rpm")
            for d in entry['devices']:
                print(f"  {d['device']:14} crankshaft {min(d['crank_main_order_rpm']):7.2f} .. "
                      f"{max(d['crank_main_order_rpm']):7.2f} rpm, gearbox input "
                      f"{min(d['gearbox_main_order_rpm']):7.2f} .. "
                      f"{max(d['gearbox_main_order_rpm']):7.2f} rpm")
        print(f"plot {args.plot}")
    print(f"campbell {args.campbell}")
