"""Independent jobs of a long command (table rows, sweep curves) on several processes."""
import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TypeVar

Job = TypeVar('Job')
Result = TypeVar('Result')


def run_jobs(function: Callable[[Job], Result], jobs: Sequence[Job], workers: int = 2,
             progress: Callable[[int, int], None] | None = None) -> list[Result]:
    """``[function(job) for job in jobs]``, on ``workers`` forked processes when more than
    one; ``progress(done, total)`` after each job."""
    results = [None] * len(jobs)
    if workers > 1 and len(jobs) > 1:
        context = multiprocessing.get_context('fork')
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(function, job): i for i, job in enumerate(jobs)}
            for done, future in enumerate(as_completed(futures), start=1):
                results[futures[future]] = future.result()
                if progress:
                    progress(done, len(jobs))
    else:
        for i, job in enumerate(jobs):
            results[i] = function(job)
            if progress:
                progress(i + 1, len(jobs))
    return results
