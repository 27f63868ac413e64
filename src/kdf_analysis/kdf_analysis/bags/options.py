"""The command-line options that name signals by path, shared by ``kdf orders``, ``kdf
estimate`` and ``kdf validate-rig`` (pure; no rclpy): ``--signal TOPIC:FIELD`` and the shaft
angle as ``--angle``, ``--angle-from-speed`` or ``--angle-from-pulses`` with
``--pulses-per-rev`` and ``--missing-teeth``; for the rig commands also the carrier speed,
the set-point and the mechanism's setting. Checked before any bag is read."""
import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING

from kdf_sim.common.validation import InputError, finite, integer

if TYPE_CHECKING:  # the paths are parsed where a command runs: kdf starts without rosbags
    from kdf_analysis.bags.paths import SignalPath


@dataclass(frozen=True)
class AngleSource:
    """Where the shaft angle comes from: a position (``kind`` 'position'), a speed to
    integrate ('speed') or a pulse train ('pulses'), at ``path``; ``option`` names it."""
    kind: str
    path: 'SignalPath'
    option: str
    pulses_per_rev: int = 1
    missing_teeth: int = 0


@dataclass(frozen=True)
class PathRequest:
    """What a command reads by path: the signal and the source of its shaft angle."""
    signal: 'SignalPath'
    angle: AngleSource


@dataclass(frozen=True)
class RigRequest(PathRequest):
    """A rig recording by path: the torque-sensor torque (``signal``), the carrier angle,
    and the carrier speed (None: the angle's derivative), the set-point, the eccentricity and
    phase (a path, a number, or None: the rig parameters')."""
    speed: 'SignalPath | None' = None
    setpoint: 'SignalPath | None' = None
    eccentricity: 'SignalPath | float | None' = None
    phase: 'SignalPath | float | None' = None


def add_signal_options(parser: argparse.ArgumentParser, signal_help: str, angle_help: str,
                       speed_flag: bool = False) -> None:
    """Adds --signal, --angle, --angle-from-speed (with ``speed_flag`` also a flag without
    a path, as kdf orders had it), --angle-from-pulses, --pulses-per-rev, --missing-teeth."""
    group = parser.add_argument_group('signals by path (any topic and message type; the '
                                      'README\'s "Your rig\'s data")')
    group.add_argument('--signal', metavar='TOPIC:FIELD', help=signal_help)
    group.add_argument('--angle', metavar='TOPIC:FIELD',
                       help=f'{angle_help} as a position (rad, wrapping or not), from any topic '
                            'and rate: put on the signal\'s times')
    speed = dict(nargs='?', const=True, default=False) if speed_flag else {}
    alone = (" (alone, without a path: the angle joint's velocity integrated, for a "
             'JointState signal)') if speed_flag else ''
    group.add_argument('--angle-from-speed', metavar='TOPIC:FIELD', **speed,
                       help=f'{angle_help} as the integral of this speed (rad/s; phases then '
                            f'refer to its first sample){alone}')
    group.add_argument('--angle-from-pulses', metavar='TOPIC:FIELD',
                       help=f'{angle_help} from this tacho pulse train (rising edges; missing '
                            'and spurious pulses repaired, 0 at the reference tooth)')
    group.add_argument('--pulses-per-rev', metavar='N',
                       help='tooth places of the pulse wheel, missing ones included (60 for 60-2)')
    group.add_argument('--missing-teeth', metavar='N',
                       help='teeth missing at the reference gap (2 for 60-2; default 0: the '
                            'first pulse is angle 0)')


def add_rig_options(parser: argparse.ArgumentParser) -> None:
    """The signal options of the rig commands, and --speed, --setpoint, --eccentricity,
    --phase."""
    add_signal_options(parser, 'the torque-sensor torque (N m) by path, instead of a kdf rig '
                               "bag's /rig/measurements", 'the carrier angle')
    group = parser.add_argument_group('rig signals by path (with --signal)')
    group.add_argument('--speed', metavar='TOPIC:FIELD',
                       help="the carrier speed (rad/s; default: the angle's derivative)")
    group.add_argument('--setpoint', metavar='TOPIC:FIELD',
                       help='the speed set-point (rad/s; needed with --signal)')
    group.add_argument('--eccentricity', metavar='M|TOPIC:FIELD',
                       help="the mechanism's eccentricity (m), a number or a path (default: the "
                            "rig parameters')")
    group.add_argument('--phase', metavar='RAD|TOPIC:FIELD',
                       help="the mechanism's phase (rad), a number or a path (default: the rig "
                            "parameters')")


def path_request(args: argparse.Namespace) -> PathRequest | None:
    """The signal and angle the options name; None without --signal (the command's own
    input). InputError for an angle option without --signal, none or two of them with it."""
    from kdf_analysis.bags.paths import parse_path
    from kdf_analysis.orders.tacho import MAX_PULSES_PER_REV
    flag = args.angle_from_speed is True
    speed = None if flag or not args.angle_from_speed else args.angle_from_speed
    given = [(option, value) for option, value in (
        ('--angle', args.angle), ('--angle-from-speed', speed),
        ('--angle-from-pulses', args.angle_from_pulses)) if value is not None]
    pulses = [(o, v) for o, v in (('--pulses-per-rev', args.pulses_per_rev),
                                  ('--missing-teeth', args.missing_teeth)) if v is not None]
    if pulses and not args.angle_from_pulses:
        raise InputError(pulses[0][0], 'goes with --angle-from-pulses TOPIC:FIELD')
    if args.signal is None:
        if given:
            raise InputError(given[0][0], 'goes with --signal TOPIC:FIELD (the signal whose '
                                          'shaft angle it is)')
        return None
    signal = parse_path(args.signal, '--signal')
    if flag:
        raise InputError('--angle-from-speed', 'with --signal, give the speed to integrate as '
                                               'TOPIC:FIELD')
    if len(given) != 1:
        raise InputError('--angle', 'with --signal, give the shaft angle once: --angle, '
                                    '--angle-from-speed or --angle-from-pulses TOPIC:FIELD' +
                         (f' (got {" and ".join(o for o, _ in given)})' if given else ''))
    option, text = given[0]
    kind = {'--angle': 'position', '--angle-from-speed': 'speed'}.get(option, 'pulses')
    path = parse_path(text, option)
    if kind != 'pulses':
        return PathRequest(signal, AngleSource(kind, path, option))
    if args.pulses_per_rev is None:
        raise InputError('--pulses-per-rev', 'is needed with --angle-from-pulses (60 for a '
                                             '60-2 wheel, 1 for a pulse a revolution)')
    places = integer('--pulses-per-rev', _number(args.pulses_per_rev, '--pulses-per-rev'), 1,
                     MAX_PULSES_PER_REV)
    missing = integer('--missing-teeth', _number(args.missing_teeth or 0, '--missing-teeth'),
                      0, max(0, places // 2 - 1))
    return PathRequest(signal, AngleSource('pulses', path, option, places, missing))


def rig_request(args: argparse.Namespace) -> RigRequest | None:
    """The rig recording the options name by path; None without --signal. InputError for a
    rig option without --signal, or --signal without --setpoint."""
    from kdf_analysis.bags.paths import parse_path
    request = path_request(args)
    extra = [(o, v) for o, v in (('--speed', args.speed), ('--setpoint', args.setpoint),
                                 ('--eccentricity', args.eccentricity),
                                 ('--phase', args.phase)) if v is not None]
    if request is None:
        if extra:
            raise InputError(extra[0][0], 'goes with --signal TOPIC:FIELD (a recording by '
                                          'path)')
        return None
    if args.setpoint is None:
        raise InputError('--setpoint', 'is needed with --signal: the speed set-point (rad/s) '
                                       'by path, TOPIC:FIELD')
    return RigRequest(request.signal, request.angle,
                      parse_path(args.speed, '--speed') if args.speed is not None else None,
                      parse_path(args.setpoint, '--setpoint'),
                      _path_or_number(args.eccentricity, '--eccentricity'),
                      _path_or_number(args.phase, '--phase'))


def _number(text, option):
    try:
        return float(text)
    except (TypeError, ValueError):
        raise InputError(option, f'must be a whole number, got {text!r}') from None


def _path_or_number(text, option):
    """A number (its option's unit) or a path; None if not given."""
    from kdf_analysis.bags.paths import parse_path
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        return parse_path(text, option)
    return finite(option, value)
