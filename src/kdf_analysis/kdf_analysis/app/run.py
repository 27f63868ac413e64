"""``kdf run``: the main job, the graph (sim, control, analysis) on a full-load run-up with the
KDF scheduled by the controller against the same run-up with e = 0."""
from kdf_analysis.app.common import add_project, project_of
from kdf_sim.common.config import load_config


def add_parser(commands):
    parser = commands.add_parser(
        'run', help='the main job: the graph (sim, control, analysis) on a full-load run-up',
        description='Runs sim, controller and analysis nodes in one process on one executor over '
                    'the scenario with the KDF scheduled by the controller from the lookup table, '
                    'then the same with e = 0, and prints the main-order reduction. ROS arguments '
                    '(--ros-args -p NODE:NAME:=VALUE, --params-file FILE) go last.')
    parser.add_argument('--out', metavar='DIR', default='kdf-out',
                        help='folder for the table and the plot (default kdf-out)')
    parser.add_argument('--table', metavar='FILE.yaml',
                        help='lookup table for the controller (default: built)')
    parser.add_argument('--no-baseline', action='store_true', help='skip the run with e = 0')
    parser.add_argument('--config', metavar='FILE',
                        help='YAML file whose run: section gives the scenario (profile, duration)')
    add_project(parser, "the powertrain run (its table, if it names one, else one built for its "
                        'KDF); the main order tracked is its own')
    parser.add_argument('--json', action='store_true',
                        help='print the summary as one JSON object on stdout')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    parser.add_argument('--foxglove', action='store_true',
                        help='serve the running graph to Foxglove (WebSocket on localhost)')
    parser.add_argument('--foxglove-port', type=int, metavar='N',
                        help='port of the live view (default 8765, Foxglove\'s; implies '
                             '--foxglove)')
    return parser


def main(args, ros):
    from kdf_analysis.app.node import check_ros
    from kdf_analysis.graph import runup
    from kdf_sim.common.outputs import dumps
    from kdf_sim.models.profile import scenario_from_config
    scenario = scenario_from_config(load_config(args.config)) if args.config else None
    project = project_of(args)
    live = args.foxglove or args.foxglove_port is not None
    # Before any work (the table takes seconds): the nodes of the graph and their parameters.
    check_ros(ros, 'sim', 'control', 'analysis',
              extra={'kdf_run_monitor': [], **({'kdf_foxglove': ['topics']} if live else {})})
    view = live_view(args.foxglove_port) if live else None
    try:
        extra = () if view is None else (lambda: live_node(view),)
        code, summary = runup.main_job(['kdf'] + ros, args.out, scenario, args.table,
                                       not args.no_baseline, not args.no_progress, args.config,
                                       project, extra)
    finally:
        if view is not None:
            view.close()
    if code:
        return code
    if summary.get('interrupted'):
        import sys
        print(f"kdf run: interrupted at {summary['sim_time_s']:.3f} s of sim time: the figures "
              'cover the run up to there', file=sys.stderr)
    if args.json:
        print(dumps(summary))
    else:
        print_summary(summary)
    return 0


def live_view(port):
    """The live view's server, on ``port`` (default 8765); one line on stderr says where."""
    import sys

    from kdf_analysis.live.server import DEFAULT_PORT, layout_file
    from kdf_analysis.nodes.foxglove_node import started_view
    view = started_view(DEFAULT_PORT if port is None else port, '--foxglove-port')
    print(f'kdf run: live view on {view.url} (in Foxglove: Open connection, Foxglove '
          f'WebSocket; the layout: {layout_file()})', file=sys.stderr)
    return view


def live_node(view):
    from kdf_analysis.nodes.foxglove_node import FoxgloveNode
    return FoxgloveNode(view=view)


def print_summary(summary):
    """The run's figures, the main-order curve by speed (controlled and with e = 0) and the
    reduction."""
    import numpy as np

    from kdf_analysis.graph import runup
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
    for speed, amplitude in zip(speeds[::stride], amplitudes[::stride], strict=True):
        line = f'  {speed:5.0f} rpm  {amplitude:6.3f} rpm'
        if baseline:
            line += f"  {np.interp(speed, *baseline):6.3f} rpm"
        print(line)
    if summary.get('reduction_db') is not None:
        band = summary['compensable_range_rpm']
        print(f"reduction_db {summary['reduction_db']:.1f} dB over "
              f"{band[0]:.0f}-{band[1]:.0f} rpm (main order, controlled against e = 0)")
    if summary.get('plot'):
        print(f"plot {summary['plot']}")
