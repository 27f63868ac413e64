"""The ``kdf`` command: one entry point for the graph and every tool.

Conventions of every sub-command: ``--help``; ``--config FILE`` (YAML) where it takes a
configuration; ``--json`` prints one JSON object on stdout; exit 0 on success and 2 on
bad input with one line naming the field and the allowed range, never a traceback.

Each command is a module of this folder with ``add_parser(commands)``, which adds its
sub-parser, and ``main(args, ros)``, which runs it; ``COMMANDS`` lists them in the order of
``kdf --help``."""
import os
import sys

from kdf_analysis.app import (
    accuracy,
    bench,
    estimate,
    node,
    orders,
    recover,
    replay,
    rig,
    run,
    sweep,
    synth,
    table,
    transfer,
    validate_rig,
)
from kdf_analysis.app.common import Parser, UsageError
from kdf_sim.common.validation import InputError

COMMANDS = (run, transfer, synth, table, sweep, orders, accuracy, replay, rig, estimate,
            validate_rig, recover, bench, node)


def split_ros_args(argv):
    """(kdf's own arguments, the ROS arguments from '--ros-args' on, for rclpy)."""
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        return argv[:i], argv[i:]
    return argv, []


def build_parser():
    parser = Parser(prog='kdf', description='Kinematically driven flywheel: simulation, control '
                                            'and analysis.')
    commands = parser.add_subparsers(dest='command', required=True, parser_class=Parser,
                                     metavar='COMMAND')
    for command in COMMANDS:
        command.add_parser(commands).set_defaults(main=command.main)
    return parser


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    # The graph talks to this machine only, unless the user opens it on purpose.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    own, ros = split_ros_args(argv)
    try:
        args = build_parser().parse_args(own)
        return args.main(args, ros)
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
