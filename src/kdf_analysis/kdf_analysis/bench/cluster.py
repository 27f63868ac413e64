"""The scaling figures of batch work (issue 17): empty tasks per second and the overhead of
a task on a Dask cluster (a LocalCluster of 1 and 2 worker processes on this machine) against
``run_jobs``' process pool; a lookup table on each; a worker's first and later task times (its
kernels kept from one task and one batch to the next); and a model of the time of a campaign
of 100 engines x 10 designs on N workers from the measured task times.

Everything shares this machine's cores: the client, the scheduler and the workers here, and
whatever else runs. A cluster's scheduler has a machine of its own; these figures bound it
from below."""
import contextlib
import logging
import math
import os
import subprocess
import sys
import time

import numpy as np

EMPTY_TASKS = {True: 200, False: 1000}  # quick, full
ORDERS_TASKS = 12  # of order tracking on a fresh cluster, half of them a second batch
ENGINES, DESIGNS = 100, 10  # the campaign: for each pair a kdf table and a kdf sweep
TABLE_SPEEDS, TABLE_LOADS = 30, 11  # kdf table's default grid (360 angles)
SWEEP_DEVICES, SWEEP_LOADS, SWEEP_SPEEDS = 5, 2, 35  # kdf sweep's default (per device row)
MEASURED_SPEEDS = 3  # a sweep row measured at so many speeds, its time scaled to SWEEP_SPEEDS
MODEL_WORKERS = (1, 2, 8, 32, 128)


def _empty(job):
    return job


def _orders_task(seed):
    """(pid, when it started (epoch s), s) of the order tracking of a 2 s record at 10 kHz
    (in a worker)."""
    from kdf_analysis.orders.tracker import track_arrays
    t = np.arange(20_000) / 10_000.0
    angle = 2 * math.pi * (20.0 * t + 5.0 * t ** 2)
    value = np.cos(1.5 * angle + seed) + 0.3 * np.cos(3 * angle)
    when, started = time.time(), time.perf_counter()
    track_arrays(t, angle, value, [1.5, 3.0, 4.5])
    return os.getpid(), when, time.perf_counter() - started


@contextlib.contextmanager
def local_cluster(workers):
    """The address of a LocalCluster of ``workers`` processes of one thread, on localhost."""
    from distributed import LocalCluster
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host='127.0.0.1', dashboard_address=None,
                      silence_logs=logging.CRITICAL) as cluster:
        yield cluster.scheduler_address


def timed(function):
    """(the wall time of ``function()`` in s, its result)."""
    started = time.perf_counter()
    result = function()
    return time.perf_counter() - started, result


def empty_rows(label, seconds, count, workers, baseline=None):
    """Rows of ``count`` empty tasks in ``seconds`` on ``workers``: tasks per second, and the
    worker time each costs (ms: wall x workers / tasks)."""
    rate, cost = count / seconds, seconds * workers / count * 1e3
    rows = [{'name': f'{count} empty tasks, {label}', 'figure': rate, 'unit': 'tasks / s',
             'target': '-'},
            {'name': f'overhead of a task, {label}', 'figure': cost, 'unit': 'ms worker time',
             'target': '-'}]
    if baseline is not None:
        for row, base in zip(rows, baseline, strict=True):
            row.update(baseline=base['figure'], baseline_name='process pool, 2 processes',
                       ratio=row['figure'] / base['figure'])
    return rows


def on_cluster(workers, quick, table):
    """The figures of a fresh LocalCluster of ``workers``: empty tasks (and a batch of two),
    and with 2 workers the first and later task times of order tracking and the lookup table
    ``table()``. A dict of seconds (and lists of task times)."""
    from kdf_sim.common import cluster
    from kdf_sim.common.batch import run_jobs
    count = EMPTY_TASKS[quick]
    figures = {}
    with local_cluster(workers) as address:
        started = time.perf_counter()
        with cluster.using(address):
            figures['connect'] = time.perf_counter() - started
            if workers == 2:  # fresh workers: their first tasks
                half = ORDERS_TASKS // 2
                figures['first'] = run_jobs(_orders_task, list(range(half)))
                figures['next'] = run_jobs(_orders_task, list(range(half)))
            run_jobs(_empty, list(range(2 * workers)))  # every worker up and serving
            figures['empty'], _ = timed(lambda: run_jobs(_empty, list(range(count))))
            figures['pair'] = min(timed(lambda: run_jobs(_empty, [0, 1]))[0] for _ in range(5))
            if workers == 2:
                figures['table'], _ = timed(table)
    return figures


def on_processes(quick, table):
    """The same figures (but the task times) on run_jobs' process pool of 2 processes."""
    from kdf_sim.common.batch import run_jobs
    count = EMPTY_TASKS[quick]
    return {'empty': timed(lambda: run_jobs(_empty, list(range(count)), 2))[0],
            'pair': min(timed(lambda: run_jobs(_empty, [0, 1], 2))[0] for _ in range(5)),
            'table': timed(table)[0]}


def kernel_rows(figures):
    """A worker's first task against its later ones, and its first of the next batch."""
    def firsts(batch):
        by_worker = {}
        for pid, _, seconds in sorted(batch, key=lambda task: task[1]):
            by_worker.setdefault(pid, []).append(seconds)
        return ([tasks[0] for tasks in by_worker.values()],
                [t for tasks in by_worker.values() for t in tasks[1:]])
    first, later = firsts(figures['first'])
    next_first, next_later = firsts(figures['next'])
    median = float(np.median(later + next_later))
    return [{'name': "order tracking 2e4 samples: a fresh worker's first task",
             'figure': max(first), 'unit': 's', 'target': '-', 'baseline': median,
             'baseline_name': 'its later tasks (median)', 'ratio': max(first) / median},
            {'name': 'order tracking 2e4 samples: first task of the next batch',
             'figure': max(next_first), 'unit': 's', 'target': '~ later tasks (kernels kept)',
             'baseline': median, 'baseline_name': 'later tasks (median)',
             'ratio': max(next_first) / median}]


def task_times(quick):
    """(s of a table row, s of a sweep's device row at SWEEP_SPEEDS speeds, s to start a
    Python with the modules of kdf table and sweep and distributed) measured here, one
    process."""
    from kdf_control.scheduling.lookup import Lookup
    from kdf_control.scheduling.table import build_table
    from kdf_sim.dynamics.sweep import DEVICES, Powertrain, rpm_grid, sweep
    from kdf_sim.models.designs import I3_DESIGN
    speeds = 10 if quick else TABLE_SPEEDS
    table, _ = timed(lambda: build_table(I3_DESIGN, np.linspace(600, 4000, speeds),
                                         np.linspace(0, 1, TABLE_LOADS), workers=1))
    powertrain = Powertrain.builtin('i3_1l0_turbo')
    # A coarse schedule: the steady states cost the same whatever it says.
    lookup = Lookup.from_table(build_table(I3_DESIGN, [800.0, 2400.0, 4000.0], [0.0, 1.0], 64,
                                           workers=1))
    grid = rpm_grid(800, 4000, MEASURED_SPEEDS)
    sweep(powertrain, grid[:1], [1.0], lookup, DEVICES, workers=1)  # compiled, warm
    rows, _ = timed(lambda: sweep(powertrain, grid, [1.0], lookup, DEVICES, workers=1))
    start, _ = timed(lambda: subprocess.run(
        [sys.executable, '-c', 'import kdf_analysis.app.main, kdf_control.scheduling.table, '
                               'kdf_sim.dynamics.sweep, kdf_analysis.plots, distributed'],
        check=True))
    return table / speeds, rows / len(DEVICES) * SWEEP_SPEEDS / MEASURED_SPEEDS, start


def campaign_hours(row, device_row, overhead, rate, command, workers):
    """Hours of the campaign (ENGINES x DESIGNS pairs, each a table of TABLE_SPEEDS row tasks
    of ``row`` s and a sweep of SWEEP_DEVICES x SWEEP_LOADS device-row tasks of ``device_row``
    s; ``overhead`` s of worker time a task; at most ``rate`` tasks/s through the scheduler;
    ``command`` s to start a kdf command and connect) on ``workers`` workers:
    (all commands at once, e.g. ``xargs -P``: the work spread over the workers, then the
    longest task; one command after the other: each batch in rounds of ``workers`` tasks)."""
    pairs = ENGINES * DESIGNS
    rows, device_rows = TABLE_SPEEDS, SWEEP_DEVICES * SWEEP_LOADS
    tasks = pairs * (rows + device_rows)
    work = pairs * (rows * row + device_rows * device_row) + tasks * overhead
    together = max(work / workers, tasks / rate) + device_row
    serial = pairs * (2 * command + math.ceil(rows / workers) * (row + overhead)
                      + math.ceil(device_rows / workers) * (device_row + overhead))
    return together / 3600, serial / 3600


def bench_cluster(quick):
    """Rows: empty tasks per second and the overhead of a task on the process pool (2
    processes) and on a LocalCluster of 1 and 2 workers; a batch of two empty tasks (the
    latency of a small batch); the lookup table on each; a worker's first and later task
    times; and the campaign's hours on N workers from the task times measured here."""
    from kdf_control.scheduling.table import build_table
    from kdf_sim.models.designs import I3_DESIGN
    speeds = 10 if quick else TABLE_SPEEDS

    def table():
        return build_table(I3_DESIGN, np.linspace(600, 4000, speeds),
                           np.linspace(0, 1, TABLE_LOADS), workers=2)
    count = EMPTY_TASKS[quick]
    pool = on_processes(quick, table)
    rows = empty_rows('process pool, 2 processes', pool['empty'], count, 2)
    clusters = {n: on_cluster(n, quick, table) for n in (1, 2)}
    for n, figures in clusters.items():
        rows += empty_rows(f'Dask, {n} worker{"s" * (n > 1)}', figures['empty'], count, n,
                           rows[:2])
    two = clusters[2]
    rows += [{'name': 'a batch of 2 empty tasks, Dask 2 workers', 'figure': two['pair'] * 1e3,
              'unit': 'ms', 'target': '-', 'baseline': pool['pair'] * 1e3,
              'baseline_name': 'process pool (forked per batch)',
              'ratio': two['pair'] / pool['pair']},
             {'name': 'connect to the scheduler', 'figure': two['connect'] * 1e3, 'unit': 'ms',
              'target': f'< {5000} (timeout)'}]
    rows.append({'name': f'lookup table {speeds} x {TABLE_LOADS}, Dask 2 workers',
                 'figure': two['table'], 'unit': 's', 'target': '-', 'baseline': pool['table'],
                 'baseline_name': 'process pool, 2 processes',
                 'ratio': two['table'] / pool['table']})
    rows += kernel_rows(two)
    row, device_row, start = task_times(quick)
    command = start + two['connect']
    rows += [{'name': f'campaign model: a table row task ({TABLE_LOADS} loads, 360 angles)',
              'figure': row, 'unit': 's (one process)', 'target': '-'},
             {'name': f'campaign model: a sweep device row task ({SWEEP_SPEEDS} speeds)',
              'figure': device_row, 'unit': f's (from {MEASURED_SPEEDS} speeds)', 'target': '-'},
             {'name': 'campaign model: a kdf command, start and connect', 'figure': command,
              'unit': 's', 'target': '-'}]
    overhead = two['empty'] * 2 / count
    rate = count / two['empty']
    for n in MODEL_WORKERS:
        together, serial = campaign_hours(row, device_row, overhead, rate, command, n)
        rows.append({'name': f'campaign {ENGINES} engines x {DESIGNS} designs (table + sweep '
                             f'each), {n} workers', 'figure': together, 'unit': 'h (all at once)',
                     'target': '-', 'baseline': serial,
                     'baseline_name': 'one command after the other', 'ratio': together / serial})
    return rows
