"""``kdf replay BAG``: a recorded bag published into the live graph, with /clock from the bag
time."""
from kdf_sim.common.validation import in_range


def add_parser(commands):
    parser = commands.add_parser(
        'replay', help='publish a recorded bag into the live graph, with /clock from the bag time',
        description='Publishes the messages of a rosbag2 (MCAP or sqlite3) on their recorded '
                    'topics, paced by their recorded times: --rate 1 as recorded, 2 twice as '
                    'fast, 0 as fast as possible. /clock follows the bag time (a bag with /clock '
                    'replays its own). Ends at the end of the bag unless --loop. Extra ROS '
                    'arguments after --ros-args.')
    parser.add_argument('bag', metavar='BAG', help='the bag folder (or file)')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='bag seconds per wall second (default 1; 0: as fast as possible)')
    parser.add_argument('--loop', action='store_true',
                        help='start again at the end (time jumps back)')
    parser.add_argument('--topics', nargs='+', default=[],
                        help='replay only these topics (default all)')
    parser.add_argument('--clock-rate', type=float, default=1000.0, metavar='HZ',
                        help='/clock messages per second of bag time (default 1000)')
    parser.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                        help='start once every replayed topic has N subscribers (default 0: at '
                             'once)')
    parser.add_argument('--no-progress', action='store_true',
                        help='do not show progress on stderr')
    return parser


def main(args, ros):
    from rclpy.parameter import Parameter

    from kdf_analysis.app.node import check_ros
    from kdf_analysis.bags.reader import bag_topics
    from kdf_analysis.nodes.replay_node import ReplayNode, message_class
    from kdf_sim.ros.spin import run_node
    check_ros(ros, 'replay', program='kdf-replay')
    in_range('--rate', args.rate, 0.0, 1000.0)
    in_range('--clock-rate', args.clock_rate, 1.0, 1e6)
    # The bag is checked before ROS starts: a broken one is one line and exit 2.
    types, _ = bag_topics(args.bag, args.topics)
    for kind in types.values():
        message_class(kind)
    wait = int(in_range('--wait-subscribers', args.wait_subscribers, 0, 100))
    overrides = [Parameter('bag', value=str(args.bag)), Parameter('rate', value=float(args.rate)),
                 Parameter('clock_rate', value=float(args.clock_rate)),
                 Parameter('loop', value=args.loop),
                 Parameter('progress', value=not args.no_progress),
                 Parameter('wait_subscribers', value=wait)]
    if args.topics:
        overrides.append(Parameter('topics', value=list(args.topics)))
    return run_node(lambda: ReplayNode(parameter_overrides=overrides), ['kdf-replay'] + ros)
