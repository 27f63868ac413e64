"""Batch jobs on a Dask cluster: within ``using(address)``, ``run_jobs`` sends its jobs to the
scheduler at ``address`` as tasks, one per job, instead of forking local processes. Without
an address nothing changes and dask is not imported (its import alone takes about a second).

- The client's IO thread starts with Ctrl-C and SIGTERM held, so that it never takes them:
  they stay the main thread's, let in between two looks at the tasks, as for the process pool;
  then the tasks left are cancelled (one running on a worker ends there, its result dropped).
- A job's function goes by reference (a module-level function): a worker imports its module
  once and keeps the numba kernels it compiled or loaded from the on-disk cache for every
  later task, of this command and of the next ones.
- A worker lost mid-run costs its tasks, which the scheduler runs again on the others; a task
  that takes down ``distributed.scheduler.allowed-failures`` workers (3 by default) is a
  ResourceError, as a scheduler that goes away is.
- The results come back in the order of the jobs, whatever order the tasks end in."""
import contextlib
import contextvars
import logging
import os
import queue
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from kdf_sim.common.batch import held_signals
from kdf_sim.common.outputs import ResourceError
from kdf_sim.common.validation import InputError, shown

VARIABLE = 'KDF_DASK_SCHEDULER'  # the scheduler's address when the command gives none
LOCAL = 'local'  # as an address: the local processes, whatever the variable says
CONNECT_TIMEOUT = 5.0  # s for the scheduler to answer
CLOSE_TIMEOUT = 2.0  # s for the client to leave it
WAIT = 0.1  # s at most between two looks at the tasks (and at Ctrl-C)
_CLIENT: contextvars.ContextVar[Any] = contextvars.ContextVar('kdf_dask_client', default=None)


def scheduler_address(option: str | None) -> tuple[str | None, str]:
    """(the scheduler's address, or None for the local processes; what gave it): ``option``
    (``--scheduler``) when given, else the environment variable ``KDF_DASK_SCHEDULER``; empty
    or ``local`` is the local processes."""
    where, address = ('--scheduler', option) if option is not None else \
        (VARIABLE, os.environ.get(VARIABLE, ''))
    address = address.strip()
    return (None if address in ('', LOCAL) else address), where


def current() -> Any:
    """The ``distributed.Client`` that ``using`` opened around this call, or None."""
    return _CLIENT.get()


@contextlib.contextmanager
def using(address: str | None, where: str = '--scheduler') -> Iterator[None]:
    """Within the block, ``run_jobs`` runs its jobs on the Dask scheduler at ``address``
    (None: on the local processes). InputError naming ``where`` for an address that is none;
    ResourceError if no scheduler answers within CONNECT_TIMEOUT."""
    if address is None:
        yield
        return
    client = connect(address, where)
    token = _CLIENT.set(client)
    try:
        yield
    finally:
        _CLIENT.reset(token)
        with held_signals(), contextlib.suppress(Exception):
            client.close(timeout=CLOSE_TIMEOUT)


def connect(address: str, where: str) -> Any:
    """A client of the scheduler at ``address`` (see ``using``), with signals held."""
    failure = None
    with held_signals():
        import distributed
        check_address(address, where)
        # Its log lines (a worker lost, a retry) are the cluster's business, not the command's
        # output: what matters reaches the command as an exception.
        logging.getLogger('distributed').setLevel(logging.CRITICAL)
        try:
            return distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except Exception:  # refused, no route, a server that is not a scheduler: no answer
            failure = ResourceError(f'{where} {shown(address, quote=False)}: no Dask scheduler '
                                    f'answers within {CONNECT_TIMEOUT:g} s')
    # Raised out of the except clause: the half-made client goes with the frames that held it,
    # now, rather than at exit, where it would wait for a loop already stopped.
    raise failure


def check_address(address: str, where: str) -> None:
    """InputError naming ``where`` unless ``address`` is a scheduler's: a scheme dask knows
    (tcp when none), a host and a port. Checked before a client is made: one made of a bad
    address is left half-open, and its end at exit waits 10 s."""
    from distributed.comm.addressing import get_address_host_port, parse_address
    from distributed.comm.registry import get_backend
    try:
        get_backend(parse_address(address)[0])
        port = get_address_host_port(address)[1]
    except ValueError as error:
        why = str(error)
    else:
        if 0 < port < 65536:
            return
        why = f'port {port} is not within 1 .. 65535'
    raise InputError(where, f'{shown(address)} is not the address of a Dask scheduler ({why}); '
                            'e.g. tcp://host:8786')


def run(client: Any, function: Callable[[Any], Any], jobs: Sequence[Any],
        progress: Callable[[int, int], None] | None, let_in: Callable[[], None]) -> list:
    """``[function(job) for job in jobs]`` as tasks of the cluster of ``client``;
    ``progress(done, total)`` as the cluster reports each task done; ``let_in()`` between
    two looks at them. A task's exception goes on as it is; on any exception the tasks left
    are cancelled."""
    from distributed import KilledWorker
    from distributed.client import FutureCancelledError
    with warnings.catch_warnings():
        # Each task holds its job whole, shared parts repeated (a recording for every start
        # of a fit): a task that any worker can run again from the graph alone, which data
        # scattered to one worker and lost with it would not be.
        warnings.filterwarnings('ignore', 'Sending large graph', UserWarning)
        futures = client.map(function, jobs, pure=False)
    index = {future.key: i for i, future in enumerate(futures)}
    ended = queue.SimpleQueue()  # the futures of the tasks that ended, as the cluster says
    for future in futures:
        future.add_done_callback(ended.put)
    results, done = [None] * len(jobs), 0
    try:
        while done < len(jobs):
            let_in()
            try:
                ready = [ended.get(timeout=WAIT)]
            except queue.Empty:
                continue
            while not ended.empty():
                ready.append(ended.get())
            # Their results in one request to each worker (a future's own result() asks for it
            # alone: half the tasks per second).
            for future, result in zip(ready, client.gather(ready), strict=True):
                i = index[future.key]
                results[i] = result
                futures[i] = None  # its result leaves the worker's memory
                done += 1
                if progress:
                    progress(done, len(jobs))
    except BaseException as error:
        with held_signals():
            gone = isinstance(error, FutureCancelledError)
            if not gone:
                client.cancel([future for future in futures if future is not None])
        if isinstance(error, KilledWorker):
            raise ResourceError(f'a task of the batch took down {error.allowed_failures} '
                                'workers of the Dask cluster (killed, or out of memory)') from None
        if gone:
            raise ResourceError('the Dask scheduler cancelled the tasks of the batch (it went '
                                'away or was restarted)') from None
        raise
    return results
