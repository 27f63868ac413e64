"""Independent jobs of a long command (table rows, sweep curves) on several processes.

The workers leave Ctrl-C to the parent (they ignore SIGINT, so that a Ctrl-C on the terminal,
which reaches the whole process group, does not make each of them print a traceback) and die
with it: when the parent is interrupted (KeyboardInterrupt, SIGTERM raised as an exception, any
error) it terminates them before the exception goes on, and on Linux a worker is killed by the
kernel when its parent dies without a word (SIGKILL). No worker outlives the command.

While the parent works with the pool, Ctrl-C and SIGTERM are held (blocked) and let in only
between two looks at the jobs: raised anywhere, the exception could land inside one of the
pool's locks and leave it taken (measured: 1 in 40 SIGTERMs left `kdf table` hanging on its
exit, its pool's manager thread waiting for a lock the interrupted main thread held).

Within ``kdf_sim.common.cluster.using(address)``, the jobs run as tasks of that Dask cluster
instead (``workers`` is the cluster's then), with the same results, progress and stops."""
import contextlib
import ctypes
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import TypeVar

from kdf_sim.common.outputs import ResourceError

Job = TypeVar('Job')
Result = TypeVar('Result')

PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when its parent dies
JOIN_TIMEOUT = 1.0  # s a terminated worker (or the pool's manager thread) has to go
STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})


def run_jobs(function: Callable[[Job], Result], jobs: Sequence[Job], workers: int = 2,
             progress: Callable[[int, int], None] | None = None) -> list[Result]:
    """``[function(job) for job in jobs]``, on ``workers`` forked processes when more than
    one, or on the Dask cluster of ``cluster.using`` around the call; ``progress(done,
    total)`` after each job. An exception of a job, Ctrl-C or SIGTERM stops every worker at
    once (cancels the cluster's tasks) and goes on; a worker that dies (killed, out of memory)
    is a ResourceError (on a cluster, its tasks run again on the others). In a daemonic
    process (a task on a Dask worker), the jobs run one after the other."""
    from kdf_sim.common import cluster  # imports no dask: that is only done with a cluster
    client = cluster.current()
    if client is not None:
        with held_signals() as let_in:
            return cluster.run(client, function, jobs, progress, let_in)
    results = [None] * len(jobs)
    # A daemonic process (a Dask worker's) may not fork: a batch of a task runs in its task.
    if workers > 1 and len(jobs) > 1 and not multiprocessing.current_process().daemon:
        with held_signals() as let_in:
            context = multiprocessing.get_context('fork')
            pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context,
                                       initializer=_worker_start, initargs=(os.getpid(),))
            try:
                _collect(pool, function, jobs, results, progress, let_in)
            except BrokenProcessPool:
                _stop(pool)
                raise ResourceError('a worker process of the batch died (killed, or out of '
                                    'memory)') from None
            except BaseException:
                _stop(pool)
                raise
            pool.shutdown()
    else:
        for i, job in enumerate(jobs):
            results[i] = function(job)
            if progress:
                progress(i + 1, len(jobs))
    return results


@contextlib.contextmanager
def held_signals() -> Iterator[Callable[[], None]]:
    """Blocks Ctrl-C and SIGTERM in this thread while the block runs; yields ``let_in()``,
    which delivers any that came meanwhile (its handler runs there: KeyboardInterrupt, or
    SIGTERM's exception). The mask is restored at the end (a signal still held fires then)."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)

    def let_in():
        if STOP_SIGNALS & signal.sigpending():
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
            signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield let_in
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _collect(pool, function, jobs, results, progress, let_in):
    """Fills ``results`` as the jobs complete; between two waits of 0.1 s at most, a held
    signal is let in."""
    futures = {pool.submit(function, job): i for i, job in enumerate(jobs)}
    pending, done = set(futures), 0
    while pending:
        let_in()
        finished, pending = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
        for future in finished:
            results[futures[future]] = future.result()
            done += 1
            if progress:
                progress(done, len(jobs))


def _stop(pool):
    """Ends the pool now, with any further signal held: the queued jobs cancelled, every
    worker terminated (killed if it does not go within JOIN_TIMEOUT), and the pool's manager
    thread given JOIN_TIMEOUT to end."""
    with held_signals():
        processes = list((getattr(pool, '_processes', None) or {}).values())
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(JOIN_TIMEOUT)
            if process.is_alive():
                process.kill()
                process.join(JOIN_TIMEOUT)
        manager = getattr(pool, '_executor_manager_thread', None)
        pool.shutdown(wait=False, cancel_futures=True)
        if manager is not None:
            manager.join(JOIN_TIMEOUT)


def _worker_start(parent):
    """In each worker: Ctrl-C is the parent's to handle, SIGTERM ends the worker at once (not
    the parent's handler, inherited by the fork; nor held, as the parent held it when it
    forked), and the worker dies with its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the parent's terminate() still holds
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
