"""``kdf synth``: mechanism parameters fitted to a demanded compensation torque (paper eq. 8)."""
from kdf_analysis.app.common import add_project, demand_source, design_from, emit, project_of
from kdf_sim.common.config import check_sections, load_config, section
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, integer, shown

POINTS = (16, 10 ** 4)  # angles over the period (a fit of all parameters at 10^4: 6 s)


def add_parser(commands):
    parser = commands.add_parser(
        'synth', help='fit mechanism parameters to a demanded compensation torque (paper eq. 8)',
        description='Least squares of the mechanism drive torque (flywheel, planet, pin block, '
                    'rod, counterweight) against the demand (an engine at an operating point, or '
                    'harmonics), over eccentricity, phase and the chosen design parameters within '
                    'bounds.')
    parser.add_argument('--config', metavar='FILE', required=True,
                        help='YAML file with a synth: section')
    add_project(parser, 'the engine (the demand, at synth.load) and the design')
    parser.add_argument('--json', action='store_true', help='print the result as one JSON object')
    parser.add_argument('--plot', metavar='FILE.png', help='write demanded against fitted torque')
    return parser


def free_bounds(spec):
    """The design parameters ``free`` of the synth section maps to [low, high]:
    {name: (low, high)}."""
    from kdf_control.scheduling.synthesis import DESIGN_PARAMETERS
    free = spec.get('free', {})
    if not isinstance(free, dict):
        raise InputError('synth.free', f'must map parameter names '
                                       f'({", ".join(DESIGN_PARAMETERS)}) to [low, high]')
    bounds = {}
    for name, value in free.items():
        if not (isinstance(value, list) and len(value) == 2):
            raise InputError(f'synth.free.{shown(name, quote=False)}', 'must be [low, high]')
        bounds[name] = (value[0], value[1])
    return bounds


def read_synth(config: dict, project=None) -> dict:
    """The checked inputs of a file's ``synth:`` section: ``torque`` (a function of the angle),
    ``speed`` (rad/s), ``source``, ``design``, ``bounds`` ({name: (low, high)}), ``points``;
    InputError naming the field otherwise."""
    from kdf_control.scheduling.synthesis import checked_bounds
    check_sections(config, {'synth'})
    spec = section(config, 'synth', {'speed_rpm', 'torque', 'engine', 'load', 'design',
                                     'overrides', 'free', 'points'}, required=('speed_rpm',))
    if project is not None:
        torque, speed, source, design = project_demand(spec, project)
    else:
        torque, _, speed, source = demand_source(spec, 'synth')
        from kdf_sim.models.designs import DESIGNS
        engine = spec.get('engine')  # the default design: the engine's, else i3_1l0_turbo
        design = design_from(spec, 'synth', engine if isinstance(engine, str)
                             and engine in DESIGNS else 'i3_1l0_turbo')
    try:
        bounds = {name: checked_bounds(name, pair) for name, pair in free_bounds(spec).items()}
    except InputError as error:
        raise error.within('', 'synth') from None
    return {'torque': torque, 'speed': speed, 'source': source, 'design': design,
            'bounds': bounds, 'points': integer('synth.points', spec.get('points', 720), *POINTS)}


def project_demand(spec, project):
    """(torque of the angle, speed rad/s, source, design) of a synth section with a project:
    its engine at ``load``, its KDF with the section's ``overrides``."""
    from kdf_sim.common.validation import in_range
    for key in ('engine', 'torque', 'design'):
        if key in spec:
            raise InputError(f'synth.{key}', 'comes from --project: leave it out')
    speed = in_range('synth.speed_rpm', spec['speed_rpm'], 1.0, 20000.0, 'rpm') * RPM
    load = in_range('synth.load', spec.get('load', 1.0), 0.0, 1.0)
    engine, design = project.engine(), project.design()
    if design is None:
        raise InputError('--project', f'{project.name} has no kdf section: size one with '
                                      'kdf design')
    overrides = spec.get('overrides', {})
    if not isinstance(overrides, dict):
        raise InputError('synth.overrides', 'must be a mapping of parameter: value')
    try:
        design = design.with_parameters(**overrides)
    except InputError as error:
        raise error.within('', 'synth.overrides') from None
    return (lambda phi: engine.torque(phi, speed, load)), speed, project.name, design


def main(args, ros):
    import numpy as np

    from kdf_control.scheduling.synthesis import period_angles, synthesise
    spec = read_synth(load_config(args.config), project_of(args))
    torque, speed, source, design, bounds = (spec[k] for k in ('torque', 'speed', 'source',
                                                               'design', 'bounds'))
    phi = period_angles(design, spec['points'])
    values = np.asarray(torque(phi), dtype=float)
    demand = values - values.mean()
    try:
        result = synthesise(design, phi, demand, speed, bounds)
    except InputError as error:
        raise error.within('', 'synth') from None
    out = {
        'values': result.values,
        'residual_rms_nm': result.residual_rms,
        'relative_residual': result.relative_residual,
        'main_order_residual': result.main_order_residual,
        'objective_nm2': result.objective,
        'active_bounds': result.active_bounds,
        'success': result.success,
        'evaluations': result.evaluations,
        'speed_rpm': speed / RPM,
        'torque_source': source,
        'design': design.engine,
        'eccentricity_max': design.eccentricity_max,
    }
    if args.plot:
        from kdf_analysis.plots import synthesis_plot
        from kdf_control.scheduling.synthesis import mechanism_torque
        fitted = design.with_parameters(**{k: v for k, v in result.values.items() if k in bounds})
        made = mechanism_torque(fitted, result.values['eccentricity'], result.values['phase'], phi,
                                speed)
        title = (f'synthesis for {source} at {speed / RPM:.0f} rpm: '
                 f'main order left {100 * result.main_order_residual:.1f} %')
        synthesis_plot(phi, demand, made, title, args.plot)
        out['plot'] = args.plot
    emit(out, args.json)
    return 0
