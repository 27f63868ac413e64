"""The multi-start of the rig fit: ``fit.estimate`` from several starts (a least-squares fit
ends in the minimum of the basin it starts in), each fit independent of the others, run
through ``run_jobs`` on the local processes or a Dask cluster with the same result as one
after the other."""
from collections.abc import Callable, Sequence

import numpy as np

from kdf_analysis.rig import fit
from kdf_sim.common.batch import run_jobs
from kdf_sim.common.validation import InputError, integer
from kdf_sim.rig import model as R

MAX_STARTS = 1000  # hours of fits on one machine: more is a cluster's campaign, not a fit
MAX_SEED = 2 ** 32 - 1  # as kdf design's --seed


def spread_starts(start: R.RigParameters, names: Sequence[str], count: int,
                  seed: int = 0) -> list[R.RigParameters]:
    """``start`` and ``count - 1`` others whose ``names`` are spread over ``R.BOUNDS`` (a
    scrambled Halton sequence of ``seed``; log-uniform over a bound that spans decades).
    InputError (``--starts``, ``--seed``) for a count or seed outside its range."""
    count = integer('--starts', count, 1, MAX_STARTS)
    seed = integer('--seed', seed, 0, MAX_SEED)
    if count == 1:
        return [start]
    from scipy.stats import qmc
    low, high = (np.array([R.BOUNDS[n][i] for n in names]) for i in (0, 1))
    decades = (low > 0) & (high > 10 * low)
    u = qmc.Halton(len(names), scramble=True, seed=seed).random(count - 1)
    values = np.where(decades, low ** (1 - u) * high ** u, low + u * (high - low))
    return [start] + [start.with_values(**dict(zip(names, map(float, row), strict=True)))
                      for row in values]


def estimate_starts(rec: fit.Recording, starts: Sequence[R.RigParameters], names: Sequence[str],
                    max_evaluations: int = 60, workers: int = 1,
                    progress: Callable[[int, int], None] | None = None
                    ) -> tuple[R.RigParameters, dict]:
    """``estimate`` from each of ``starts``, the fits independent (``run_jobs``: on
    ``workers`` processes, or the Dask cluster in use), each of ``max_evaluations`` model runs;
    ``progress(fits done, fits)``. Returns the fit of least final cost (the first of equal
    ones) with its report, which lists every start's values, the values its fit ended at,
    its cost, runs and status (or why it failed) under ``starts``, and the index of the best
    as ``best_start``. A start whose model diverges is left out; InputError if every one
    does."""
    names = list(names)
    fit.check_fit(names, max_evaluations)
    if not starts:
        raise InputError('starts', 'give at least one start')
    jobs = [(rec, start, names, max_evaluations) for start in starts]
    fits = run_jobs(_fit, jobs, workers, progress)
    if all(isinstance(one, InputError) for one in fits):
        raise fits[0]
    best = min((i for i, one in enumerate(fits) if not isinstance(one, InputError)),
               key=lambda i: fits[i][1]['cost_final'])
    fitted, report = fits[best]
    report['starts'] = [
        {'start': {n: float(getattr(start, n)) for n in names},
         **({'error': str(one)} if isinstance(one, InputError) else
            {'fitted': {n: float(getattr(one[0], n)) for n in names},
             **{k: one[1][k] for k in ('cost_final', 'evaluations', 'status')}})}
        for start, one in zip(starts, fits, strict=True)]
    report['best_start'] = best
    return fitted, report


def _fit(job):
    """One start's fit (in a worker): (fitted, report), or the InputError of a model that
    diverges at that start."""
    rec, start, names, max_evaluations = job
    try:
        return fit.estimate(rec, start, names, max_evaluations)
    except InputError as error:
        if error.field != '--params':
            raise
        return error
