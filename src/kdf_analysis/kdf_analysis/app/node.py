"""``kdf node NAME``: one node started alone (as ros2 run would)."""

# name: (module, class) of the node, imported when it starts.
NODES = {
    'sim': ('kdf_sim.nodes.sim_node', 'SimNode'),
    'control': ('kdf_control.nodes.control_node', 'ControlNode'),
    'analysis': ('kdf_analysis.nodes.analysis_node', 'AnalysisNode'),
    'replay': ('kdf_analysis.nodes.replay_node', 'ReplayNode'),
}


def add_parser(commands):
    parser = commands.add_parser(
        'node', help='start one node alone (as ros2 run would)',
        description='Starts one node; ROS arguments (--ros-args -p NAME:=VALUE, --params-file '
                    'FILE) go last. Stops on Ctrl-C or SIGTERM.')
    parser.add_argument('name', choices=sorted(NODES), help='which node')
    return parser


def main(args, ros):
    import importlib

    from kdf_sim.ros.spin import run_node
    module, name = NODES[args.name]
    return run_node(getattr(importlib.import_module(module), name), [f'kdf-{args.name}'] + ros)
