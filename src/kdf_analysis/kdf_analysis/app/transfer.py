"""``kdf transfer``: the ideal transfer function psi(phi) for a desired compensation torque
(paper eq. 3-7)."""
from kdf_analysis.app.common import demand_source, emit
from kdf_sim.common.config import check_sections, load_config, section
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, in_range, integer


def add_parser(commands):
    parser = commands.add_parser(
        'transfer', help='ideal transfer function psi(phi) for a desired compensation torque '
                         '(paper eq. 3-7)',
        description='Computes the transfer function psi(phi) that makes a flywheel of the given '
                    'inertia, at uniform crank speed, demand exactly the compensation torque (its '
                    'mean removed); C1 from the periodicity psi(period) = period.')
    parser.add_argument('--config', metavar='FILE', required=True,
                        help='YAML file with a transfer: section (inertia, speed_rpm, torque, '
                             'period, points)')
    parser.add_argument('--json', action='store_true', help='print the result as one JSON object')
    parser.add_argument('--plot', metavar='FILE.png', help='write a plot of the result')
    return parser


def read_transfer(config: dict) -> dict:
    """The checked inputs of a file's ``transfer:`` section, by the names of
    ``ideal_transfer``'s arguments (``torque`` a function of the angle, ``speed`` in rad/s),
    and ``source`` (what the torque is); InputError naming the field otherwise."""
    from kdf_sim.models.transfer import INERTIA, PERIOD, POINTS
    check_sections(config, {'transfer'})
    spec = section(config, 'transfer', {'inertia', 'speed_rpm', 'period', 'torque', 'engine',
                                        'load', 'points'}, required=('inertia', 'speed_rpm'))
    torque, own_period, speed, source = demand_source(spec, 'transfer')
    if 'period' not in spec and not PERIOD[0] <= own_period <= PERIOD[1]:
        raise InputError('transfer.torque.harmonics', f'the orders repeat only every '
                         f'{own_period:g} rad (2 pi over their greatest common divisor), '
                         f'beyond [{PERIOD[0]:g}, {PERIOD[1]:g}] rad: give transfer.period')
    return {'torque': torque, 'speed': speed, 'source': source,
            'inertia': in_range('transfer.inertia', spec['inertia'], *INERTIA, 'kg m^2'),
            'period': in_range('transfer.period', spec.get('period', own_period), *PERIOD, 'rad'),
            'points': integer('transfer.points', spec.get('points', 10001), *POINTS)}


def main(args, ros):
    from kdf_sim.models.transfer import ideal_transfer
    spec = read_transfer(load_config(args.config))
    source = spec.pop('source')
    try:
        t = ideal_transfer(**spec)
    except InputError as error:
        raise error.within('', 'transfer') from None
    result = {
        'feasible': t.feasible,
        'C1': t.c1 if t.feasible else None,
        'psi_minus_phi_pp_rad': t.psi_minus_phi_pp if t.feasible else None,
        'relative_acceleration_max_rad_s2': t.relative_acceleration_max if t.feasible else None,
        'dpsi_min': float(t.dpsi.min()) if t.feasible else None,
        'dpsi_max': float(t.dpsi.max()) if t.feasible else None,
        'period_rad': t.period,
        'speed_rpm': spec['speed'] / RPM,
        'inertia_kg_m2': t.inertia,
        'torque_source': source,
        'mean_removed_nm': t.mean_removed,
        'min_feasible_speed_rpm': t.min_feasible_speed / RPM,
        'min_feasible_inertia_kg_m2': t.min_feasible_inertia,
        'points': int(t.phi.size),
    }
    if args.plot:
        from kdf_analysis.plots import transfer_plot
        transfer_plot(t, args.plot)
        result['plot'] = args.plot
    emit(result, args.json)
    return 0
