"""``kdf node NAME``: one node started alone (as ros2 run would)."""

# name: (module, class) of the node, imported when it starts.
NODES = {
    'sim': ('kdf_sim.nodes.sim_node', 'SimNode'),
    'control': ('kdf_control.nodes.control_node', 'ControlNode'),
    'analysis': ('kdf_analysis.nodes.analysis_node', 'AnalysisNode'),
    'replay': ('kdf_analysis.nodes.replay_node', 'ReplayNode'),
    'foxglove': ('kdf_analysis.nodes.foxglove_node', 'FoxgloveNode'),
}
# name: (ROS node name, the modules of its PARAMETERS lists)
SPECS = {
    'sim': ('kdf_sim', ('kdf_sim.runtime.parameters',)),
    'control': ('kdf_control', ('kdf_control.supervision.parameters', 'kdf_control.runtime.edge')),
    'analysis': ('kdf_analysis', ('kdf_analysis.nodes.analysis_node',)),
    'replay': ('kdf_replay', ('kdf_analysis.nodes.replay_node',)),
    'foxglove': ('kdf_foxglove', ('kdf_analysis.nodes.foxglove_node',)),
}


def add_parser(commands):
    parser = commands.add_parser(
        'node', help='start one node alone (as ros2 run would)',
        description='Starts one node; ROS arguments (--ros-args -p NAME:=VALUE, --params-file '
                    'FILE, -r FROM:=TO) go last. Stops on Ctrl-C or SIGTERM. foxglove serves '
                    'the graph to Foxglove (ws://localhost:8765 unless -p port:=N).')
    parser.add_argument('name', choices=sorted(NODES), help='which node')
    return parser


def node_parameters(*names, extra=None):
    """{ROS node name: its parameter names} of the kdf nodes ``names`` (sim, control, analysis,
    replay, foxglove), with ``extra`` nodes ({name: parameter names}) besides."""
    import importlib
    nodes = dict(extra or {})
    for name in names:
        node, modules = SPECS[name]
        nodes[node] = [spec.name for module in modules
                       for spec in importlib.import_module(module).PARAMETERS]
    return nodes


def check_ros(ros, *names, extra=None, program='kdf'):
    """The ROS arguments ``ros`` checked before any work, against the nodes ``names`` of the
    process (``kdf_sim.ros.arguments.check``): InputError naming the first bad one."""
    from kdf_sim.ros.arguments import check
    return check(ros, node_parameters(*names, extra=extra), program)


def main(args, ros):
    import importlib

    from kdf_sim.ros.spin import run_node
    check_ros(ros, args.name, program=f'kdf-{args.name}')
    module, name = NODES[args.name]
    return run_node(getattr(importlib.import_module(module), name), [f'kdf-{args.name}'] + ros)
