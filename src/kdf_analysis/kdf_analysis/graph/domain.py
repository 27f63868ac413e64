"""The ROS domain of the main job's graph: one no other graph on this machine uses.

``kdf run`` owns its whole graph: another graph on the same ROS domain would publish into it
(two runs at once each took the other's commands and reported another reduction). Without
``ROS_DOMAIN_ID`` it takes a domain of its own, reserved for as long as it runs in two ways
that other programs on this machine see: a lock file ``kdf-ros-domain-N.lock`` in the
temporary folder (kdf's own), and the port ``32768 + N`` held open (the reservation of ROS's
``domain_coordinator``, which the ROS test tools use). With ``ROS_DOMAIN_ID`` set it runs
there, and refuses if another ``kdf run`` holds that domain. Both are released by the kernel
when the process ends, however it ends."""
import contextlib
import fcntl
import os
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

from kdf_sim.common.outputs import ResourceError
from kdf_sim.ros.arguments import domain_id

PORT_BASE = 32768  # domain_coordinator's: port PORT_BASE + N held = domain N in use
DOMAINS = range(1, 102)  # 0 is the default every other ROS program shares; 101 the last


@contextlib.contextmanager
def graph_domain() -> Iterator[int]:
    """The ROS domain of the graph, reserved while the block runs (``ROS_DOMAIN_ID`` set to
    it for rclpy, and restored after)."""
    domain = domain_id()
    if domain is not None:
        lock = _lock(domain)
        if lock is None:
            raise ResourceError(f'ROS domain {domain} (ROS_DOMAIN_ID) is in use by another kdf '
                                'run on this machine: its graph would mix with this one; give '
                                'this run another ROS_DOMAIN_ID, or none (kdf run then takes a '
                                'free domain)')
        with lock:
            yield domain
        return
    start = os.getpid() % len(DOMAINS)
    for k in range(len(DOMAINS)):
        domain = DOMAINS[(start + k) % len(DOMAINS)]
        reserved = _reserve(domain)
        if reserved is None:
            continue
        with reserved:
            os.environ['ROS_DOMAIN_ID'] = str(domain)
            try:
                yield domain
            finally:
                os.environ.pop('ROS_DOMAIN_ID', None)
        return
    raise ResourceError(f'no free ROS domain on this machine (all of {DOMAINS.start}-'
                        f'{DOMAINS.stop - 1} are held): set ROS_DOMAIN_ID')


def _reserve(domain):
    """Both reservations of ``domain`` (an ExitStack that releases them), or None if either
    is held elsewhere."""
    lock = _lock(domain)
    if lock is None:
        return None
    stack = contextlib.ExitStack()
    stack.enter_context(lock)
    port = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        port.bind(('', PORT_BASE + domain))
    except OSError:
        port.close()
        stack.close()
        return None
    stack.callback(port.close)
    return stack


def _lock(domain):
    """The lock file of ``domain``, locked (a context manager that unlocks it), or None if
    another process holds it (or it cannot be opened at all)."""
    path = Path(tempfile.gettempdir()) / f'kdf-ros-domain-{domain}.lock'
    try:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        with contextlib.suppress(OSError):  # every user's kdf can lock it (umask aside)
            os.fchmod(descriptor, 0o666)
    except PermissionError:  # another user's: a lock needs no write access
        try:
            descriptor = os.open(path, os.O_RDONLY)
        except OSError:
            return None
    except OSError:
        return None
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(descriptor)
        return None
    try:  # who holds it, for whoever looks
        os.ftruncate(descriptor, 0)
        os.write(descriptor, f'{os.getpid()}\n'.encode())
    except OSError:
        pass
    return contextlib.closing(_Descriptor(descriptor))


class _Descriptor:
    def __init__(self, descriptor):
        self.descriptor = descriptor

    def close(self):
        os.close(self.descriptor)  # the lock goes with it
