"""The ``kdf`` command: one entry point for the graph and every tool.

Conventions of every sub-command: ``--help``; ``--config FILE`` (YAML) where it takes a
configuration; ``--json`` prints one JSON object on stdout; exit 0 on success and 2 on
bad input with one line naming the field and the allowed range, never a traceback.

Each command is a module of this folder with ``add_parser(commands)``, which adds its
sub-parser, and ``main(args, ros)``, which runs it; ``COMMANDS`` lists them in the order of
``kdf --help``."""
import os
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

from kdf_analysis.app import (
    accuracy,
    bench,
    design,
    estimate,
    importer,
    node,
    orders,
    project,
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
from kdf_sim.common.outputs import ResourceError
from kdf_sim.common.validation import InputError, shown

COMMANDS = (run, project, transfer, synth, table, design, sweep, orders, accuracy, replay, rig,
            estimate, validate_rig, recover, importer, bench, node)
# The commands that take ROS arguments (bench checks and refuses them itself).
ROS_COMMANDS = {command.__name__ for command in (run, replay, node, bench)}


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
    """Runs one command; the exit code: 0 done, 2 bad input (one line naming the field), 1 a
    failure of the machine (one line naming the resource) or an internal error (one line
    naming the log file that holds its traceback), 130 after Ctrl-C, 143 after SIGTERM."""
    process = argv is None  # the whole process (not a call from a test or a script)
    argv = sys.argv[1:] if argv is None else argv
    # The graph talks to this machine only, unless the user opens it on purpose.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    own, ros = split_ros_args(argv)
    # Started with stdout closed, Python drops what is printed; full, it fails at exit: both
    # are errors of the command, named, while it runs.
    stdout, stderr = sys.stdout, sys.stderr
    sys.stdout = StandardOutput(stdout)
    if stderr is None:  # started with stderr closed: progress and errors go nowhere
        sys.stderr = open(os.devnull, 'w', encoding='utf-8')
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        args = build_parser().parse_args(own)
        if ros and args.main.__module__ not in ROS_COMMANDS:
            raise UsageError(f'kdf {args.command}: --ros-args: this command starts no ROS node '
                             '(ROS arguments go to run, node, replay)')
        code = args.main(args, ros)
        sys.stdout.flush()  # a full or closed stdout fails here, not at exit
        return code
    except UsageError as error:
        return _fail(str(error), 2, process)
    except InputError as error:
        return _fail(f'kdf: error: {error}', 2, process)
    except BrokenPipeError:
        # The reader of stdout went away (`kdf ... | head`): not an error of kdf.
        if process:
            os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
        return 0
    except Terminated:
        return _fail('kdf: stopped (SIGTERM)', 143, process)
    except KeyboardInterrupt:
        if process:
            _forget_interrupt()
        return _fail('kdf: interrupted', 130, process)
    except ResourceError as error:
        return _fail(f'kdf: error: {error}', 1, process)
    except OSError as error:
        where = shown(str(error.filename), quote=False) if error.filename else 'output'
        return _fail(f'kdf: error: {where}: {error.strerror or error}', 1, process)
    except Exception:  # the one place an unforeseen error is caught
        return _fail(f'kdf: internal error: {crash_report()}', 1, process)
    finally:
        signal.signal(signal.SIGTERM, previous)
        sys.stdout = stdout if stdout is not None else sys.stdout


class StandardOutput:
    """``stream`` (stdout, or None when closed) with a failed write as a ResourceError naming
    stdout; a reader that went away stays a BrokenPipeError (not an error of kdf)."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text):
        if self.stream is None:
            raise ResourceError('stdout: standard output is closed')
        try:
            return self.stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as error:
            raise ResourceError(f'stdout: {error.strerror or error}') from None

    def flush(self):
        if self.stream is None:
            return
        try:
            self.stream.flush()
        except BrokenPipeError:
            raise
        except OSError as error:
            raise ResourceError(f'stdout: {error.strerror or error}') from None

    def __getattr__(self, name):
        return getattr(self.stream, name)


class Terminated(BaseException):
    """SIGTERM, raised where the command is (as Ctrl-C raises KeyboardInterrupt), so that it
    stops the same way: workers ended, no half-written output."""


def _on_sigterm(signum, frame):
    raise Terminated


def _forget_interrupt():
    """Clears CPython's mark of an unhandled Ctrl-C. An ``exec`` of a string that Ctrl-C
    interrupts (numba and dataclasses compile code so) sets it although kdf handles the
    KeyboardInterrupt, and the interpreter then kills itself with SIGINT at exit instead of
    exiting 130; the next ``exec`` of a string clears it."""
    exec('pass')


def _fail(line, code, process):
    """Prints ``line`` on stderr (if stderr is still there) and returns ``code``; in a whole
    ``process``, what stdout still holds is dropped unless the input was bad."""
    try:
        print(line, file=sys.stderr)
    except OSError:
        pass
    if process and code != 2:
        # Whatever stdout still holds cannot be written: do not fail again at exit.
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
        except OSError:
            pass
    return code


def crash_report():
    """Writes the traceback of the exception being handled to a log file; the one line that
    says what failed and where the traceback is."""
    kind, error, _ = sys.exc_info()
    name = f'kdf-crash-{time.strftime("%Y%m%d-%H%M%S")}-{os.getpid()}.log'
    path = Path(tempfile.gettempdir()) / name
    try:
        path.write_text(''.join(traceback.format_exc()), encoding='utf-8')
        where = f'the traceback is in {path}'
    except OSError:
        where = 'its traceback could not be written'
    message = str(error).splitlines()[0][:200] if str(error) else ''
    return f'{kind.__name__}{": " + message if message else ""}; {where} (please report it)'
