"""Batch work on a Dask cluster (issue 17): on a LocalCluster of two worker processes
(localhost only) `kdf table`, a sweep, an orders-like batch of records and the multi-start of
the rig fit give the local run's results bit for bit; a worker killed mid-run costs a retry of
its task, not the run; the kernels compile once per worker; Ctrl-C cancels the tasks in one
line; the default path imports no dask; an address that does not answer is one line."""
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from harness import KDF

SMALL_TABLE = 'table:\n  speed_rpm: [1000, 2000, 3000]\n  load: [0.5, 1.0]\n  points: 32\n'
LARGE_TABLE = 'table:\n  speed_rpm: {start: 600, stop: 4000, count: 400}\n  points: 64\n'
ORDERS = [1.5, 3.0]


@pytest.fixture(scope='module')
def dask_cluster():
    """(scheduler address, a client of it) of two worker processes of one thread each."""
    import logging

    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                      dashboard_address=None, silence_logs=logging.CRITICAL) as cluster, \
            Client(cluster, set_as_default=False) as client:
        client.get_task_stream()  # the scheduler records tasks from now on
        yield cluster.scheduler_address, client


def get_task_stream(client):
    """The task stream of the scheduler of ``client`` while a block runs (``.data``)."""
    import distributed
    return distributed.get_task_stream(client)


def tasks_of(stream, prefix):
    """The tasks of a task stream whose key starts with ``prefix``."""
    return [task for task in stream.data if str(task['key']).startswith(prefix)]


# --- the commands and batches: the same results on the cluster ------------------------------

LOCAL_TABLE = '''
import sys
from kdf_analysis.app.main import main
code = main(['table', '--config', 'small.yaml', '--output', 'local.yaml', '--no-progress',
             '--scheduler', 'local'])
print(code, sorted({m.split('.')[0] for m in sys.modules} & {'dask', 'distributed'}))
'''


def test_table_on_the_cluster_is_the_local_table(dask_cluster, tmp_path, capsys, monkeypatch):
    from kdf_analysis.app.main import main
    address, client = dask_cluster
    (tmp_path / 'small.yaml').write_text(SMALL_TABLE)
    # The local run: --scheduler local wins over the variable, and no dask is imported.
    local = subprocess.run([sys.executable, '-c', LOCAL_TABLE], cwd=tmp_path, text=True,
                           capture_output=True, timeout=120,
                           env=dict(os.environ, KDF_DASK_SCHEDULER='foo://not-used'))
    assert local.stdout.splitlines()[-1] == '0 []', local.stderr
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv('KDF_DASK_SCHEDULER', address)
    with get_task_stream(client) as stream:
        code = main(['table', '--config', 'small.yaml', '--output', 'cluster.yaml'])
    err = capsys.readouterr().err
    assert code == 0, err
    assert len(tasks_of(stream, '_worker_row')) == 3  # one per speed, on the cluster
    assert 'kdf table: 100% (3/3 speeds' in err  # progress from the task stream
    assert (tmp_path / 'cluster.yaml').read_text() == (tmp_path / 'local.yaml').read_text()


def test_sweep_on_the_cluster_is_the_local_sweep(dask_cluster, tmp_path):
    from kdf_control.scheduling.lookup import Lookup
    from kdf_control.scheduling.table import build_table
    from kdf_sim.common import cluster
    from kdf_sim.dynamics.sweep import Powertrain, sweep
    address, client = dask_cluster
    powertrain = Powertrain.builtin('i3_1l0_turbo')
    lookup = Lookup.from_table(build_table(powertrain.design, [1000.0, 3000.0], [0.5, 1.0],
                                           32, workers=1))
    run = (powertrain, [1200.0, 2400.0], [1.0], lookup, ['kdf_scheduled', 'dmf_cpva'])
    local = sweep(*run, workers=2)
    seen = []
    with get_task_stream(client) as stream, cluster.using(address):
        remote = sweep(*run, workers=2, progress=lambda done, total: seen.append(done))
    assert len(tasks_of(stream, '_device_row')) == 2 and seen == [1, 2]
    assert json.dumps(remote) == json.dumps(local)  # every float to the last bit


def _record(seed):
    """A record of 1.5th and 3rd orders over a speed ramp, with noise (time, angle, value)."""
    rng = np.random.default_rng(seed)
    t = np.arange(40_000) / 10_000.0
    angle = 2 * math.pi * (15.0 * t + 5.0 * t ** 2)
    value = np.cos(1.5 * angle + 0.3 * seed) + 0.4 * np.cos(3 * angle) \
        + 0.05 * rng.standard_normal(t.size)
    return t, angle, value


def _orders_job(job):
    """A bag's order tracking, as `kdf orders` over many bags does it (in a worker), with the
    worker's pid and its kernels' compilations and cache loads; a job with a ``marker`` file
    that does not exist yet kills its worker the first time it runs."""
    from numba.core.registry import CPUDispatcher

    from kdf_analysis.orders import kernels, window_kernels
    from kdf_analysis.orders.tracker import track_arrays
    seed, marker = job
    if marker is not None and not os.path.exists(marker):
        Path(marker).write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    result = track_arrays(*_record(seed), ORDERS)
    dispatchers = [d for module in (kernels, window_kernels) for d in vars(module).values()
                   if isinstance(d, CPUDispatcher)]
    compiled = sum(len(d.overloads) + sum(d.stats.cache_hits.values())
                   + sum(d.stats.cache_misses.values()) for d in dispatchers)
    arrays = {k: v for k, v in result.items() if k != 'plan'}
    return arrays, os.getpid(), compiled


def same_arrays(a, b):
    # Within 1e-12 of each array's largest value: numba's cached object code of the order
    # kernels (which a worker loads) and a fresh compile (of the first process on a machine)
    # may round a few sums differently under the kernels' reassociation (measured up to
    # 1.3e-15 rad); processes that load the same code agree bit for bit.
    def close(x, y):
        scale = np.nanmax(np.abs(y)) if np.isfinite(y).any() else 0.0
        return x.shape == y.shape and np.allclose(x, y, rtol=0.0, atol=1e-12 * scale,
                                                  equal_nan=True)
    return a.keys() == b.keys() and all(close(a[k], b[k]) for k in a)


@pytest.fixture(scope='module')
def local_orders():
    """The orders-like batch's results on the local processes."""
    from kdf_sim.common.batch import run_jobs
    return [r[0] for r in run_jobs(_orders_job, [(seed, None) for seed in range(6)], 2)]


def test_an_orders_batch_on_the_cluster_is_the_local_one(dask_cluster, local_orders):
    from kdf_sim.common import cluster
    from kdf_sim.common.batch import run_jobs
    address, _ = dask_cluster
    with cluster.using(address):
        remote = run_jobs(_orders_job, [(seed, None) for seed in range(6)])
    assert all(same_arrays(r[0], a) for r, a in zip(remote, local_orders, strict=True))
    # A worker keeps its kernels: its later tasks find them as its first left them.
    by_worker = {}
    for _, pid, compiled in remote:
        by_worker.setdefault(pid, []).append(compiled)
    assert all(len(set(counts)) == 1 and counts[0] > 0 for counts in by_worker.values())
    assert max(len(counts) for counts in by_worker.values()) > 1


def test_a_worker_killed_mid_run_costs_a_retry_not_the_run(dask_cluster, local_orders,
                                                           tmp_path):
    from kdf_sim.common import cluster
    from kdf_sim.common.batch import run_jobs
    address, client = dask_cluster
    marker = tmp_path / 'killed'
    jobs = [(seed, str(marker) if seed == 2 else None) for seed in range(6)]
    with cluster.using(address):
        remote = run_jobs(_orders_job, jobs)
    killed = int(marker.read_text())
    assert all(same_arrays(r[0], a) for r, a in zip(remote, local_orders, strict=True))
    assert remote[2][1] != killed  # run again, on another worker process
    client.wait_for_workers(2, timeout=60)  # the nanny restarts the one killed


def _nested(job):
    """A task whose own batch runs in it (a Dask worker is daemonic: it may not fork)."""
    from kdf_sim.common.batch import run_jobs
    return run_jobs(abs, [-job, -2 * job], workers=2)


def test_a_task_may_run_a_batch_of_its_own(dask_cluster):
    from kdf_sim.common import cluster
    from kdf_sim.common.batch import run_jobs
    with cluster.using(dask_cluster[0]):
        assert run_jobs(_nested, [1, 2]) == [[1, 2], [2, 4]]


def test_the_fit_from_several_starts_is_the_same_on_the_cluster(dask_cluster):
    from kdf_analysis.rig import fit
    from kdf_analysis.rig.starts import estimate_starts, spread_starts
    from kdf_sim.common import cluster
    from kdf_sim.rig import model as R
    hidden = R.DEFAULT_RIG.with_values(coupling_stiffness=1.2e4, coupling_damping=3.0)
    s = R.simulate(hidden, R.SpeedSchedule.ramp(600.0, 1200.0, 1.0, hold=1.0), 2.0, 2000.0,
                   noise=True, seed=1)
    n = s['time'].size
    rec = fit.recording({'time': s['time'], 'torque_sensor_torque': s['torque_sensor'],
                         'carrier_angle': s['carrier_angle'],
                         'speed_setpoint': s['speed_setpoint'],
                         'eccentricity': np.full(n, hidden.eccentricity),
                         'phase': np.full(n, hidden.phase)})
    names = ['coupling_stiffness', 'coupling_damping']
    starts = spread_starts(R.DEFAULT_RIG, names, 2, seed=4)
    one_by_one = estimate_starts(rec, starts, names, 3, workers=1)
    with cluster.using(dask_cluster[0]):
        fitted, report = estimate_starts(rec, starts, names, 3)
    assert fitted == one_by_one[0]
    assert json.dumps(report) == json.dumps(one_by_one[1])
    costs = [s['cost_final'] for s in report['starts']]
    assert report['cost_final'] == min(costs) and len(costs) == 2


# --- stops and failures ---------------------------------------------------------------------

def scheduler_tasks(client):
    return client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks))


def test_ctrl_c_during_a_cluster_run_cancels_its_tasks_in_one_line(dask_cluster, tmp_path):
    address, client = dask_cluster
    (tmp_path / 'large.yaml').write_text(LARGE_TABLE)
    process = subprocess.Popen(KDF + ['table', '--config', 'large.yaml', '--no-progress',
                                      '--scheduler', address], cwd=tmp_path, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               start_new_session=True)
    deadline = time.monotonic() + 60
    while not any(str(key).startswith('_worker_row') for keys in client.processing().values()
                  for key in keys) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert process.poll() is None, process.communicate()
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=30)
    assert process.returncode == 130 and err.strip() == 'kdf: interrupted', err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['large.yaml']  # no output
    deadline = time.monotonic() + 10  # the tasks go: none queued or running for long
    while scheduler_tasks(client) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert scheduler_tasks(client) == 0


class Stopped(BaseException):
    """SIGTERM, raised as kdf's handler raises it."""


def test_sigterm_during_a_cluster_run_cancels_its_tasks(dask_cluster):
    from kdf_sim.common import cluster
    from kdf_sim.common.batch import run_jobs
    address, client = dask_cluster

    def stop(signum, frame):
        raise Stopped

    def progress(done, total):  # held until run_jobs lets it in, between two looks
        os.kill(os.getpid(), signal.SIGTERM)
    previous = signal.signal(signal.SIGTERM, stop)
    try:
        with cluster.using(address):
            with pytest.raises(Stopped):
                run_jobs(time.sleep, [0.0] + [0.5] * 40, progress=progress)
            # Cancelled, not left to the client's end: gone while it is still connected.
            deadline = time.monotonic() + 10
            while scheduler_tasks(client) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert scheduler_tasks(client) == 0
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_an_address_that_does_not_answer_is_one_line(tmp_path, capsys, monkeypatch):
    from kdf_analysis.app.main import main
    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    monkeypatch.chdir(tmp_path)
    started = time.monotonic()
    code = main(['design', '--project', 'i3_1l0_turbo', '--out', 'out', '--no-progress',
                 '--scheduler', f'tcp://127.0.0.1:{port}'])
    took = time.monotonic() - started
    assert code == 1 and capsys.readouterr().err == (
        f'kdf: error: --scheduler tcp://127.0.0.1:{port}: no Dask scheduler answers within '
        '5 s\n')
    assert took < 30  # its timeout of 5 s, with a generous margin for a loaded machine
    assert not (tmp_path / 'out' / 'front.json').exists()


@pytest.mark.parametrize('option, variable, where', [
    (['--scheduler', 'foo://host:8786'], 'tcp://127.0.0.1:1', '--scheduler'),
    ([], 'host-without-port', 'KDF_DASK_SCHEDULER')])
def test_a_scheduler_address_that_is_none_is_bad_input(tmp_path, capsys, monkeypatch, option,
                                                       variable, where):
    from kdf_analysis.app.main import main
    (tmp_path / 'small.yaml').write_text(SMALL_TABLE)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv('KDF_DASK_SCHEDULER', variable)
    assert main(['table', '--config', 'small.yaml', '--no-progress'] + option) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'kdf: error: {where}: ') and 'is not the address of a Dask ' \
        'scheduler' in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ['small.yaml']


def test_the_campaign_model_against_its_closed_form():
    from kdf_analysis.bench.cluster import campaign_hours
    # 1000 pairs of a table (30 rows of 1 s) and a sweep (10 device rows of 2 s).
    together, serial = campaign_hours(1.0, 2.0, 0.0, math.inf, 0.0, 1)
    assert together == pytest.approx((50_000 + 2) / 3600)  # and the last task
    assert serial == pytest.approx(50_000 / 3600)
    # 64 workers, one after the other: two starts of 0.5 s and a round of each batch, 4 s a
    # pair; all at once, a scheduler of 10 tasks/s bounds them: 40000 tasks in 4000 s.
    together, serial = campaign_hours(1.0, 2.0, 0.0, 10.0, 0.5, 64)
    assert together == pytest.approx((4000 + 2) / 3600) and serial == pytest.approx(4000 / 3600)
