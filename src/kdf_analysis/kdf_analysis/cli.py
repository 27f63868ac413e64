"""The ``kdf`` command: one entry point for the graph and every tool.

Conventions of every sub-command: ``--help``; ``--config FILE`` (YAML) where it takes a
configuration; ``--json`` prints one JSON object on stdout; exit 0 on success and 2 on
bad input with one line naming the field and the allowed range, never a traceback."""
import argparse
import json
import os
import sys

from kdf_sim.config import load_config
from kdf_sim.validation import InputError

NODES = {
    'sim': ('kdf_sim.sim_node', 'SimNode'),
    'control': ('kdf_control.control_node', 'ControlNode'),
    'analysis': ('kdf_analysis.analysis_node', 'AnalysisNode'),
}


class UsageError(Exception):
    pass


class Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in one line with exit code 2."""

    def error(self, message):
        raise UsageError(f'{self.prog}: {message}')


def split_ros_args(argv):
    """(kdf's own arguments, the ROS arguments from '--ros-args' on, for rclpy)."""
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        return argv[:i], argv[i:]
    return argv, []


def build_parser():
    parser = Parser(prog='kdf', description='Kinematically driven flywheel: simulation, control and analysis.')
    commands = parser.add_subparsers(dest='command', required=True, parser_class=Parser, metavar='COMMAND')

    run = commands.add_parser('run', help='run the graph (sim, control, analysis) on the built-in scenario',
                              description='Runs sim, controller and analysis nodes in one process on one executor '
                                          'until the scenario ends, then prints a summary. ROS arguments '
                                          '(--ros-args -p NODE:NAME:=VALUE, --params-file FILE) go last.')
    run.add_argument('--config', metavar='FILE',
                     help='YAML file whose run: section gives the scenario (profile, duration)')
    run.add_argument('--json', action='store_true', help='print the summary as one JSON object on stdout')
    run.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    transfer = commands.add_parser(
        'transfer', help='ideal transfer function psi(phi) for a desired compensation torque (paper eq. 3-7)',
        description='Computes the transfer function psi(phi) that makes a flywheel of the given inertia, at '
                    'uniform crank speed, demand exactly the compensation torque (its mean removed); C1 from '
                    'the periodicity psi(period) = period.')
    transfer.add_argument('--config', metavar='FILE', required=True,
                          help='YAML file with a transfer: section (inertia, speed_rpm, torque, period, points)')
    transfer.add_argument('--json', action='store_true', help='print the result as one JSON object')
    transfer.add_argument('--plot', metavar='FILE.png', help='write a plot of the result')

    node = commands.add_parser('node', help='start one node alone (as ros2 run would)',
                               description='Starts one node; ROS arguments (--ros-args -p NAME:=VALUE, '
                                           '--params-file FILE) go last. Stops on Ctrl-C or SIGTERM.')
    node.add_argument('name', choices=sorted(NODES), help='which node')
    return parser


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    # The graph talks to this machine only, unless the user opens it on purpose.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    own, ros = split_ros_args(argv)
    try:
        args = build_parser().parse_args(own)
        return COMMANDS[args.command](args, ros)
    except UsageError as error:
        print(error, file=sys.stderr)
        return 2
    except InputError as error:
        print(f'kdf: error: {error}', file=sys.stderr)
        return 2


def command_run(args, ros):
    from . import graph
    scenario = graph.scenario_from_config(load_config(args.config)) if args.config else None
    code, summary = graph.run(['kdf'] + ros, scenario, progress=not args.no_progress)
    if code:
        return code
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"sim time {summary['sim_time_s']:.3f} s in {summary['wall_time_s']:.2f} s wall "
              f"(real-time factor {summary['real_time_factor']:.2f})")
        for topic, count in summary['messages'].items():
            print(f'  {topic:<20} {count:8d} messages')
        print(f"main order {summary['main_order']:g} of {summary['tracked_signal']}:")
        for speed, amplitude in zip(summary['speed_rpm'][::max(1, len(summary['speed_rpm']) // 12)],
                                    summary['crank_main_order_rpm'][::max(1, len(summary['speed_rpm']) // 12)]):
            print(f'  {speed:7.0f} rpm  {amplitude:8.3f} rpm')
    return 0


def command_node(args, ros):
    import importlib

    from kdf_sim.rosutil import spin
    module, name = NODES[args.name]
    node_class = getattr(importlib.import_module(module), name)
    code, _ = spin(lambda: [node_class()], [f'kdf-{args.name}'] + ros,
                   done=lambda nodes: getattr(nodes[0], 'finished', False))
    return code


def command_transfer(args, ros):
    from kdf_sim.config import check_sections, section
    from kdf_sim.engine import HarmonicTorque
    from kdf_sim.profile import RPM
    from kdf_sim.transfer import ideal_transfer
    from kdf_sim.validation import in_range

    config = load_config(args.config)
    check_sections(config, {'transfer'})
    spec = section(config, 'transfer', {'inertia', 'speed_rpm', 'period', 'torque', 'points'},
                   required=('inertia', 'speed_rpm', 'torque'))
    torque = HarmonicTorque.from_config(spec['torque'], 'transfer.torque')
    speed_rpm = in_range('transfer.speed_rpm', spec['speed_rpm'], 0.0, 20000.0, 'rpm', low_open=True)
    try:
        t = ideal_transfer(torque.torque, spec['inertia'], speed_rpm * RPM, spec.get('period', torque.period),
                           spec.get('points', 10001))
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
        'speed_rpm': speed_rpm,
        'inertia_kg_m2': t.inertia,
        'mean_removed_nm': t.mean_removed,
        'min_feasible_speed_rpm': t.min_feasible_speed / RPM,
        'min_feasible_inertia_kg_m2': t.min_feasible_inertia,
        'points': int(t.phi.size),
    }
    if args.plot:
        from .plots import transfer_plot
        transfer_plot(t, args.plot)
        result['plot'] = args.plot
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f'{key:34} {value if not isinstance(value, float) else f"{value:.7g}"}')
    return 0


COMMANDS = {'run': command_run, 'transfer': command_transfer, 'node': command_node}


if __name__ == '__main__':
    sys.exit(main())
