"""Independent jobs of a long command (table rows, sweep curves) on several processes."""
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed


def run_jobs(function, jobs, workers=2, progress=None):
    """``[function(job) for job in jobs]``, on ``workers`` forked processes when more than
    one; ``progress(done, total)`` after each job."""
    results = [None] * len(jobs)
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context('fork')) as pool:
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
