"""The ``kdf`` command: one entry point for the graph and every tool.

Conventions of every sub-command: ``--help``; ``--config FILE`` (YAML) where it takes a
configuration; ``--json`` prints one JSON object on stdout; exit 0 on success and 2 on
bad input with one line naming the field and the allowed range, never a traceback."""
import argparse
import json
import os
import sys

from kdf_sim.common.config import load_config
from kdf_sim.common.validation import InputError

NODES = {
    'sim': ('kdf_sim.nodes.sim_node', 'SimNode'),
    'control': ('kdf_control.nodes.control_node', 'ControlNode'),
    'analysis': ('kdf_analysis.nodes.analysis_node', 'AnalysisNode'),
    'replay': ('kdf_analysis.nodes.replay_node', 'ReplayNode'),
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

    run = commands.add_parser('run', help='the main job: the graph (sim, control, analysis) on a full-load run-up',
                              description='Runs sim, controller and analysis nodes in one process on one executor '
                                          'over the scenario with the KDF scheduled by the controller from the '
                                          'lookup table, then the same with e = 0, and prints the main-order '
                                          'reduction. ROS arguments (--ros-args -p NODE:NAME:=VALUE, '
                                          '--params-file FILE) go last.')
    run.add_argument('--out', metavar='DIR', default='kdf-out', help='folder for the table and the plot '
                                                                     '(default kdf-out)')
    run.add_argument('--table', metavar='FILE.yaml', help='lookup table for the controller (default: built)')
    run.add_argument('--no-baseline', action='store_true', help='skip the run with e = 0')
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

    synth = commands.add_parser(
        'synth', help='fit mechanism parameters to a demanded compensation torque (paper eq. 8)',
        description='Least squares of the mechanism drive torque (flywheel, planet, pin block, rod, counterweight) '
                    'against the demand (an engine at an operating point, or harmonics), over eccentricity, phase '
                    'and the chosen design parameters within bounds.')
    synth.add_argument('--config', metavar='FILE', required=True, help='YAML file with a synth: section')
    synth.add_argument('--json', action='store_true', help='print the result as one JSON object')
    synth.add_argument('--plot', metavar='FILE.png', help='write demanded against fitted torque')

    table = commands.add_parser(
        'table', help='lookup tables e(speed, load) and beta(speed, load) for the controller',
        description='Synthesises eccentricity and phase over a grid of speed and load for a fixed mechanism, '
                    'writes the table the controller reads (YAML) and a PNG of the maps.')
    table.add_argument('--config', metavar='FILE', help='YAML file with a table: section')
    table.add_argument('--design', metavar='ENGINE', help='built-in design (by engine name); default i3_1l0_turbo')
    table.add_argument('--output', metavar='FILE.yaml', default='kdf_table.yaml',
                       help='table file to write (default kdf_table.yaml)')
    table.add_argument('--plot', metavar='FILE.png', help='maps to write (default: the output name with .png)')
    table.add_argument('--workers', type=int, help='processes (default 2)')
    table.add_argument('--json', action='store_true', help='print a summary as one JSON object')
    table.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    sweep = commands.add_parser(
        'sweep', help="the paper's Fig. 6: main-order vibration over speed for KDF, DMF and SMF",
        description='Steady states over speed at each load for the KDF with fixed eccentricity (e_max) and '
                    'with eccentricity and phase from the lookup table, the DMF and the single mass flywheel; '
                    'with --engine mendes2008_6cyl --device none, the vibratory torques of its crankshaft.')
    sweep.add_argument('--engine', default='i3_1l0_turbo', help='built-in engine (default i3_1l0_turbo)')
    sweep.add_argument('--device', action='append', help='kdf_fixed, kdf_scheduled, dmf, smf, dmf_cpva (repeat; default '
                                                          'all), or none (crankshaft check of mendes2008_6cyl)')
    sweep.add_argument('--load', action='append', type=float, help='load 0..1 (repeat; default 1.0 and 0.5)')
    sweep.add_argument('--speed-rpm', nargs=3, type=float, metavar=('START', 'STOP', 'COUNT'),
                       help='speed grid (default 800 4000 35; 1000 2550 16 for --device none)')
    sweep.add_argument('--table', metavar='FILE.yaml', help='lookup table from kdf table (default: built for '
                                                            'the engine\'s design)')
    sweep.add_argument('--workers', type=int, default=2, help='processes (default 2)')
    sweep.add_argument('--plot', metavar='FILE.png', default='kdf_sweep.png', help='plot (default kdf_sweep.png)')
    sweep.add_argument('--campbell', metavar='FILE.png', default='kdf_campbell.png',
                       help='Campbell diagram of the models\' eigenfrequencies and the engine orders '
                            '(default kdf_campbell.png)')
    sweep.add_argument('--json', action='store_true', help='print the curves as one JSON object')
    sweep.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    orders = commands.add_parser(
        'orders', help='offline order tracking of a recorded bag (any rosbag2 with sensor_msgs/JointState)',
        description='Tracks orders of one joint signal of a JointState topic in a rosbag2 (MCAP or sqlite3): '
                    'the shaft angle is that joint\'s position (or --angle-joint), unwrapped and counted from the '
                    'cycle start. Writes orders.csv, orders.json, map.png and cuts.png into --out.')
    orders.add_argument('bag', metavar='BAG', help='the bag folder (or file)')
    orders.add_argument('--topic', default='/joint_states', help='JointState topic (default /joint_states)')
    orders.add_argument('--joint', default='crankshaft', help='joint whose signal is tracked (default crankshaft)')
    orders.add_argument('--field', default='velocity', help='position, velocity or effort (default velocity)')
    orders.add_argument('--angle-joint', help='joint whose position is the shaft angle (default: --joint)')
    orders.add_argument('--angle-from-speed', action='store_true',
                        help='integrate the angle joint\'s velocity for the angle (a record without angles; phases '
                             'then refer to the first sample)')
    orders.add_argument('--orders', nargs='+', type=float, default=[1.5, 3.0], help='orders (default 1.5 3)')
    orders.add_argument('--window-angle', type=float, default=4 * 3.141592653589793,
                        help='window in shaft angle (rad; default 4 pi, one four-stroke cycle)')
    orders.add_argument('--hop-angle', type=float, default=2 * 3.141592653589793,
                        help='shaft angle between windows (rad; default 2 pi)')
    orders.add_argument('--map-max-order', type=float, default=12.0, help='highest order of the map (default 12)')
    orders.add_argument('--out', default='kdf-orders', help='folder for the files (default kdf-orders)')
    orders.add_argument('--json', action='store_true', help='print the result as one JSON object')
    orders.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    accuracy = commands.add_parser(
        'accuracy', help='accuracy of the order tracking on synthetic records with known truth',
        description='Runs the accuracy cases of the order tracker (noise, run-ups, an amplitude step, close '
                    'orders, encoder errors, a resonance) and prints per case and order the amplitude and phase '
                    'error against the Cramer-Rao bound of the window and the latency of a step.')
    accuracy.add_argument('--seed', type=int, default=1, help='seed of the noise (default 1)')
    accuracy.add_argument('--json', action='store_true', help='print the results as one JSON object')
    accuracy.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    replay = commands.add_parser(
        'replay', help='publish a recorded bag into the live graph, with /clock from the bag time',
        description='Publishes the messages of a rosbag2 (MCAP or sqlite3) on their recorded topics, paced by '
                    'their recorded times: --rate 1 as recorded, 2 twice as fast, 0 as fast as possible. '
                    '/clock follows the bag time (a bag with /clock replays its own). Ends at the end of the '
                    'bag unless --loop. Extra ROS arguments after --ros-args.')
    replay.add_argument('bag', metavar='BAG', help='the bag folder (or file)')
    replay.add_argument('--rate', type=float, default=1.0, help='bag seconds per wall second (default 1; 0: as '
                                                                'fast as possible)')
    replay.add_argument('--loop', action='store_true', help='start again at the end (time jumps back)')
    replay.add_argument('--topics', nargs='+', default=[], help='replay only these topics (default all)')
    replay.add_argument('--clock-rate', type=float, default=1000.0, metavar='HZ',
                        help='/clock messages per second of bag time (default 1000)')
    replay.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                        help='start once every replayed topic has N subscribers (default 0: at once)')
    replay.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    rig = commands.add_parser(
        'rig', help='run the test-rig model and record it as a rosbag2 (or print its modes)',
        description='Runs the rig model (motor and stand flywheel under speed control, coupling, the mechanism with '
                    'backlash) at a speed or over a speed ramp and records what the rig measures into a rosbag2 '
                    '(/joint_states, /rig/measurements). Default: 2 s at 600 rpm, then 600 -> 1500 rpm in 8 s, '
                    'e = 4 mm. With --modes: the eigenfrequencies and a Campbell diagram instead.')
    rig.add_argument('--speed-rpm', type=float, help='a constant speed (rpm); with --modes the speed of the '
                                                     'linearisation (default 600)')
    rig.add_argument('--ramp', nargs=2, type=float, metavar=('START', 'STOP'), help='a ramp (rpm; default 600 1500)')
    rig.add_argument('--hold', type=float, help='s at the ramp\'s start speed first (default 2)')
    rig.add_argument('--ramp-time', type=float, default=8.0, help='s of the ramp (default 8)')
    rig.add_argument('--duration', type=float, help='s of recording (default: hold + ramp, or 2 at a constant speed)')
    rig.add_argument('--eccentricity', type=float, help='m (default 0.004)')
    rig.add_argument('--phase', type=float, help='rad: center gear angle (default 0)')
    rig.add_argument('--params', metavar='FILE.yaml', help='rig parameters (a rig: section; kdf estimate writes one)')
    rig.add_argument('--bag', default='kdf-rig-bag', help='the new bag folder (default kdf-rig-bag)')
    rig.add_argument('--storage', default='mcap', help='mcap (default) or sqlite3')
    rig.add_argument('--noise', action='store_true', help='add sensor noise (torque 0.3 N m, rod force 15 N, '
                                                          'acceleration 0.2 rad/s^2, one sigma)')
    rig.add_argument('--seed', type=int, default=0, help='seed of the noise (default 0)')
    rig.add_argument('--sample-rate', type=float, default=5000.0, help='Hz (default 5000)')
    rig.add_argument('--step', type=float, default=5e-5, help='integrator step, s (default 5e-5)')
    rig.add_argument('--settle', type=float, default=1.0, help='s run before the recording starts (default 1)')
    rig.add_argument('--modes', action='store_true', help='print the eigenfrequencies and write the Campbell diagram')
    rig.add_argument('--campbell', default='kdf-rig-campbell.png', help='Campbell PNG of --modes')
    rig.add_argument('--json', action='store_true', help='print the result as one JSON object')
    rig.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    estimate = commands.add_parser(
        'estimate', help='fit rig parameters to a rig recording',
        description='Fits chosen rig parameters within physical bounds to a recording (a bag with /rig/measurements) '
                    'on the torque trace at the start speed and the 1.5th and 3rd order over the ramp; prints the '
                    'estimates with 95 % intervals and the correlation of model and measurement, and writes the '
                    'fitted parameter file.')
    estimate.add_argument('bag', metavar='BAG', help='the bag folder (or file)')
    estimate.add_argument('--fit', nargs='+', default=['coupling_stiffness', 'coupling_damping', 'carrier_friction'],
                          help='parameters to fit (default coupling_stiffness coupling_damping carrier_friction)')
    estimate.add_argument('--params', metavar='FILE.yaml', help='the model to start from (default built-in)')
    estimate.add_argument('--out', default='kdf-rig-fitted.yaml', help='fitted parameter file '
                                                                      '(default kdf-rig-fitted.yaml)')
    estimate.add_argument('--max-evaluations', type=int, default=60, help='model runs at most (default 60)')
    estimate.add_argument('--json', action='store_true', help='print the report as one JSON object')
    estimate.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    validate = commands.add_parser(
        'validate-rig', help='the paper\'s Fig. 9 for a rig recording: model against measurement',
        description='(a) the torque over time at the start speed, (b) the 1.5th and 3rd order over speed, model '
                    'against measurement, with the first eigenfrequency marked: fig9.png and fig9.json in --out.')
    validate.add_argument('bag', metavar='BAG', help='the bag folder (or file)')
    validate.add_argument('--params', metavar='FILE.yaml', help='rig parameters (default built-in)')
    validate.add_argument('--trace-length', type=float, default=0.3, help='s of torque trace in (a) (default 0.3)')
    validate.add_argument('--out', default='kdf-validate-rig', help='folder for the files (default kdf-validate-rig)')
    validate.add_argument('--json', action='store_true', help='print the result as one JSON object')
    validate.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    recover = commands.add_parser(
        'recover', help='a complete bag from an MCAP recording that was never closed (SIGKILL)',
        description='Reads the complete chunks of an MCAP recording without index or metadata (its recorder was '
                    'killed) and writes them into a new, complete bag; the chunk being written when it stopped '
                    'is lost.')
    recover.add_argument('bag', metavar='BAG', help='the bag folder (or .mcap file)')
    recover.add_argument('--out', required=True, help='the new bag folder')
    recover.add_argument('--json', action='store_true', help='print the result as one JSON object')
    recover.add_argument('--no-progress', action='store_true', help='do not show progress on stderr')

    bench = commands.add_parser('bench', help='measure the speed figures of kdf on this machine',
                                description='Runs every benchmark and prints one table: what was measured, the '
                                            'figure, the target, and a baseline measured in the same run.')
    bench.add_argument('--quick', action='store_true', help='smaller sizes (under a minute)')
    bench.add_argument('--json', action='store_true', help='print the rows as one JSON object')
    bench.add_argument('--soak', type=float, metavar='SECONDS',
                       help='instead: the graph as three processes paced at 1 kHz for SECONDS (600 for ten '
                            'minutes), with each process\'s memory growth; writes kdf-soak.csv and kdf-soak.png')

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
    except BrokenPipeError:
        # The reader of stdout went away (`kdf ... | head`): not an error of kdf.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def command_run(args, ros):
    import numpy as np

    from kdf_analysis.graph import runup
    from kdf_sim.models.profile import scenario_from_config
    scenario = scenario_from_config(load_config(args.config)) if args.config else None
    code, summary = runup.main_job(['kdf'] + ros, args.out, scenario, args.table, not args.no_baseline,
                                   not args.no_progress)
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
        # The curves of the plot and of reduction_db: after the start-up transient, by speed.
        speeds, amplitudes = runup.settled_curve(summary, summary['settle_time_s'])
        baseline = summary.get('baseline')
        if baseline:
            baseline = runup.settled_curve(baseline, summary['settle_time_s'])
        stride = max(1, len(speeds) // 12)
        print(f"  {'speed':>9}  {'controlled':>10}" + (f"  {'e = 0':>8}" if baseline else ''))
        for speed, amplitude in zip(speeds[::stride], amplitudes[::stride]):
            line = f'  {speed:5.0f} rpm  {amplitude:6.3f} rpm'
            if baseline:
                line += f"  {np.interp(speed, *baseline):6.3f} rpm"
            print(line)
        if summary.get('reduction_db') is not None:
            band = summary['compensable_range_rpm']
            print(f"reduction_db {summary['reduction_db']:.1f} dB over {band[0]:.0f}-{band[1]:.0f} rpm "
                  f"(main order, controlled against e = 0)")
        if summary.get('plot'):
            print(f"plot {summary['plot']}")
    return 0


def command_node(args, ros):
    import importlib

    from kdf_sim.ros.spin import run_node
    module, name = NODES[args.name]
    return run_node(getattr(importlib.import_module(module), name), [f'kdf-{args.name}'] + ros)


def command_replay(args, ros):
    from rclpy.parameter import Parameter

    from kdf_analysis.bags.reader import bag_topics
    from kdf_analysis.nodes.replay_node import ReplayNode, message_class
    from kdf_sim.common.validation import in_range
    from kdf_sim.ros.spin import run_node
    in_range('--rate', args.rate, 0.0, 1000.0)
    in_range('--clock-rate', args.clock_rate, 1.0, 1e6)
    # The bag is checked before ROS starts: a broken one is one line and exit 2.
    types, _ = bag_topics(args.bag, args.topics)
    for kind in types.values():
        message_class(kind)
    overrides = [Parameter('bag', value=str(args.bag)), Parameter('rate', value=float(args.rate)),
                 Parameter('clock_rate', value=float(args.clock_rate)), Parameter('loop', value=args.loop), Parameter('progress', value=not args.no_progress),
                 Parameter('wait_subscribers', value=int(in_range('--wait-subscribers', args.wait_subscribers, 0,
                                                                  100)))]
    if args.topics:
        overrides.append(Parameter('topics', value=list(args.topics)))
    return run_node(lambda: ReplayNode(parameter_overrides=overrides), ['kdf-replay'] + ros)


def command_accuracy(args, ros):
    from kdf_analysis.orders import accuracy
    from kdf_sim.common.progress import Progress
    bar = Progress('kdf accuracy', len(accuracy.CASES), 'cases', enabled=not args.no_progress)
    results = accuracy.run(args.seed, bar.update)
    bar.close()
    if args.json:
        print(json.dumps({'sigmas': accuracy.SIGMAS, 'cases': results}))
    else:
        print(accuracy.format_results(results))
    return 0


def command_bench(args, ros):
    import platform

    from kdf_analysis.bench import suite as bench
    from kdf_sim.common.progress import Progress
    if args.soak is not None:
        from kdf_sim.common.validation import in_range
        seconds = in_range('--soak', args.soak, 5.0, 86400.0, 's')
        bar = Progress('kdf bench --soak', seconds, 's')
        rows = bench.soak(seconds, bar.update)
    else:
        bar = Progress('kdf bench', len(bench.BENCHMARKS), 'benchmarks')
        rows = bench.run(args.quick, progress=bar.update)
    bar.close()
    machine = f'{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}'
    if args.json:
        print(json.dumps({'machine': machine, 'quick': args.quick, 'rows': rows}))
    else:
        print(f'machine: {machine}')
        print(bench.format_rows(rows))
    return 0


def pure(module, function):
    """A command that needs no ROS: ``module.function(args)``, imported when it runs."""
    def command(args, ros):
        import importlib
        return getattr(importlib.import_module(f'kdf_analysis.{module}'), function)(args)
    return command


COMMANDS = {'run': command_run, 'accuracy': command_accuracy, 'bench': command_bench, 'replay': command_replay,
            'node': command_node,
            'transfer': pure('app.design', 'transfer'), 'synth': pure('app.design', 'synth'),
            'table': pure('app.design', 'table'), 'sweep': pure('app.design', 'sweep_command'),
            'orders': pure('app.orders', 'orders'), 'rig': pure('app.rig', 'rig_command'),
            'estimate': pure('app.rig', 'estimate_command'), 'validate-rig': pure('app.rig', 'validate_command'),
            'recover': pure('bags.recover', 'command')}


if __name__ == '__main__':
    sys.exit(main())
