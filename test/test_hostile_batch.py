"""Hostile input, batch work (issue 18): Ctrl-C and kill in `kdf table`, `kdf sweep`, the
table of `kdf run` and `kdf bench --soak` (every command stops within about a second, says so
in one line, leaves no process and no half-written output), the outputs of these commands
(checked before the work, written whole: a full disk or /dev/full is an error) and the size of
the work a table or a sweep may ask for."""
import os
import signal
import stat
import subprocess
import sys
import time

import pytest

from harness import KDF, run_kdf

LARGE_TABLE = 'table:\n  speed_rpm: {start: 600, stop: 4000, count: 2000}\n  points: 64\n'
SMALL_TABLE = 'table:\n  speed_rpm: [1000, 2000]\n  load: [0.5, 1.0]\n  points: 32\n'
DONE = {signal.SIGINT: (130, 'kdf: interrupted'), signal.SIGTERM: (143, 'kdf: stopped (SIGTERM)')}


def children(pid):
    """The pids of every descendant of ``pid`` (from /proc)."""
    parents = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat', encoding='ascii') as status:
                    fields = status.read().rsplit(')', 1)[1].split()
            except OSError:
                continue
            if fields[0] != 'Z':
                parents.setdefault(int(fields[1]), []).append(int(entry))
    found, todo = [], [pid]
    while todo:
        kids = parents.get(todo.pop(), [])
        found += kids
        todo += kids
    return found


def running(pids):
    """Those of ``pids`` that still run (not gone, not a zombie)."""
    alive = []
    for pid in pids:
        try:
            with open(f'/proc/{pid}/stat', encoding='ascii') as status:
                if status.read().rsplit(')', 1)[1].split()[0] != 'Z':
                    alive.append(pid)
        except OSError:
            pass
    return alive


def start(args, cwd, env=None):
    return subprocess.Popen(KDF + list(args), cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env=dict(os.environ, **(env or {})))


def wait_for_workers(process, count=1, timeout=60.0):
    """The descendants of ``process`` once it has ``count`` of them (the batch has begun)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        kids = children(process.pid)
        if len(kids) >= count:
            return kids
        time.sleep(0.05)
    raise AssertionError('the batch did not start')


def interrupt(process, kids, sig, group=False):
    """Sends ``sig`` (to the process group with ``group``: a Ctrl-C on the terminal) and
    returns (exit code, stderr, seconds to exit); asserts that no descendant is left."""
    sent = time.monotonic()
    if group:
        os.killpg(process.pid, sig)
    else:
        process.send_signal(sig)
    try:
        _, err = process.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise AssertionError(f'no exit within 10 s of {sig!r}') from None
    took = time.monotonic() - sent
    deadline = time.monotonic() + 2.0
    while running(kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = running(kids)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, f'processes left running: {left}'
    return process.returncode, err, took


def error_lines(stderr):
    """The lines of stderr that are not progress or node logs."""
    return [line for line in stderr.splitlines()
            if line.strip() and not line.startswith(('kdf table:', 'kdf sweep:', 'kdf run',
                                                     'kdf bench', '['))]


def assert_stopped(code, err, took, sig):
    assert (code, error_lines(err)) == (DONE[sig][0], [DONE[sig][1]]), err
    assert 'Traceback' not in err
    assert took < 2.0, f'took {took:.1f} s to stop'


def no_temporaries(folder):
    return [p.name for p in folder.iterdir() if p.name.startswith('.') and p.suffix == '.tmp']


# --- Ctrl-C and kill in batch work ---------------------------------------------------------

@pytest.mark.parametrize('sig, group', [(signal.SIGINT, False), (signal.SIGINT, True),
                                        (signal.SIGTERM, False)],
                         ids=['SIGINT', 'Ctrl-C to the group', 'SIGTERM'])
def test_table_stops_at_once_with_its_workers(sig, group, tmp_path):
    (tmp_path / 'large.yaml').write_text(LARGE_TABLE)
    process = start(['table', '--config', 'large.yaml', '--output', 'out/t.yaml'], tmp_path)
    kids = wait_for_workers(process, 2)
    time.sleep(0.5)  # well into the rows
    code, err, took = interrupt(process, kids, sig, group)
    assert_stopped(code, err, took, sig)
    assert sorted(p.name for p in (tmp_path / 'out').iterdir()) == []  # no table, no plot


def test_table_workers_die_with_a_killed_parent(tmp_path):
    (tmp_path / 'large.yaml').write_text(LARGE_TABLE)
    process = start(['table', '--config', 'large.yaml', '--no-progress'], tmp_path)
    kids = wait_for_workers(process, 2)
    process.kill()
    process.communicate()
    deadline = time.monotonic() + 3.0
    while running(kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = running(kids)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_sweep_stops_at_once_with_its_workers(sig, tmp_path):
    process = start(['sweep', '--no-progress'], tmp_path)
    kids = wait_for_workers(process, 2)  # building its table
    code, err, took = interrupt(process, kids, sig)
    assert_stopped(code, err, took, sig)
    assert list(tmp_path.iterdir()) == []


def test_run_stops_while_it_builds_its_table(tmp_path):
    process = start(['run', '--out', 'out', '--no-progress'], tmp_path)
    kids = wait_for_workers(process, 2)
    code, err, took = interrupt(process, kids, signal.SIGINT, group=True)
    assert_stopped(code, err, took, signal.SIGINT)
    assert list((tmp_path / 'out').iterdir()) == []  # no table, not half of one


def test_soak_stops_its_node_processes(ros_domain, tmp_path):
    process = start(['bench', '--soak', '60'], tmp_path, {'KDF_BENCH_DOMAIN': str(ros_domain)})
    kids = wait_for_workers(process, 3)
    time.sleep(1.0)
    code, err, took = interrupt(process, kids, signal.SIGTERM)
    assert_stopped(code, err, took, signal.SIGTERM)
    assert not list(tmp_path.glob('kdf-soak*'))


def test_run_jobs_stops_the_workers_on_an_error_in_the_parent():
    from kdf_sim.common import batch

    def progress(done, total):
        raise KeyboardInterrupt
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        batch.run_jobs(time.sleep, [2.0] * 4, workers=2, progress=progress)
    assert time.monotonic() - started < 3.5  # the first jobs, not all four
    assert not running(children(os.getpid()))


def _die(_):
    os.kill(os.getpid(), signal.SIGKILL)


def test_run_jobs_a_worker_killed_is_one_line():
    from kdf_sim.common.batch import run_jobs
    from kdf_sim.common.outputs import ResourceError
    with pytest.raises(ResourceError, match='worker process of the batch died'):
        run_jobs(_die, [1, 2, 3], workers=2)
    assert not running(children(os.getpid()))


def _fail(job):
    if job == 1:
        raise ValueError('job 1 failed')
    time.sleep(5.0)


def test_run_jobs_an_error_of_a_job_stops_the_others():
    from kdf_sim.common.batch import run_jobs
    started = time.monotonic()
    with pytest.raises(ValueError, match='job 1 failed'):
        run_jobs(_fail, [0, 1, 2, 3], workers=2)
    assert time.monotonic() - started < 4.0
    assert not running(children(os.getpid()))


# --- outputs --------------------------------------------------------------------------------

def table_cli(tmp_path, *args):
    (tmp_path / 'small.yaml').write_text(SMALL_TABLE)
    result = subprocess.run(KDF + ['table', '--config', 'small.yaml', '--no-progress', *args],
                            cwd=tmp_path, capture_output=True, text=True, timeout=120)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert 'Traceback' not in result.stderr
    return result.returncode, lines


@pytest.mark.parametrize('args, code, field', [
    (['--output', 'a_folder'], 2, '--output: a_folder is a folder, not a file'),
    (['--output', '/proc/sys/t.yaml'], 2, '--output: /proc/sys cannot be written'),
    (['--output', 'small.yaml/t.yaml'], 2, '--output: small.yaml is a file, not a folder'),
    (['--output', ''], 2, '--output: . is a folder'),
    (['--output', 't.yaml', '--plot', 'a_folder'], 2, '--plot: a_folder is a folder'),
    (['--output', 't.yaml', '--plot', '/proc/version/x.png'], 2, '--plot: /proc/version is a'),
    (['--output', 't.yaml', '--plot', 't.yaml'], 2, '--plot: t.yaml is the table file itself'),
    (['--output', 't.png'], 2, '--plot: t.png is the table file itself'),
    (['--output', '/dev/full', '--plot', 'x.png'], 1,
     'kdf: error: /dev/full: cannot be written: No space left'),
    (['--output', 't.yaml', '--plot', '/dev/full'], 1, '/dev/full: cannot be written'),
    (['--workers', '0'], 2, '--workers: must be in [1, 64], got 0'),
], ids=['output a folder', 'output folder not writable', 'output folder a file', 'output empty',
        'plot a folder', 'plot folder a file', 'plot the table', 'default plot the table',
        'table to /dev/full', 'plot to /dev/full', 'workers 0 (was taken as 2)'])
def test_table_outputs(args, code, field, tmp_path):
    (tmp_path / 'a_folder').mkdir()
    got, lines = table_cli(tmp_path, *args)
    assert got == code and len(lines) == 1 and field in lines[0], lines
    assert stat.S_ISCHR(os.stat('/dev/full').st_mode)  # the device is still the device
    assert not no_temporaries(tmp_path)
    if code == 2:  # refused before any work: nothing written
        assert sorted(p.name for p in tmp_path.iterdir()) == ['a_folder', 'small.yaml']
    elif args[1] != '/dev/full':  # the table is whole, the plot is not there at all
        assert (tmp_path / 't.yaml').read_text().startswith('# Lookup table')
        assert sorted(p.name for p in tmp_path.iterdir()) == ['a_folder', 'small.yaml', 't.yaml']


def test_table_into_a_new_folder_and_to_devices(tmp_path):
    got, lines = table_cli(tmp_path, '--output', 'new/t.yaml', '--json')
    assert got == 0 and lines == []
    assert sorted(p.name for p in (tmp_path / 'new').iterdir()) == ['t.png', 't.yaml']
    got, lines = table_cli(tmp_path, '--output', '/dev/null', '--plot', '/dev/null')
    assert got == 0 and lines == []
    assert stat.S_ISCHR(os.stat('/dev/null').st_mode)


@pytest.mark.skipif(os.geteuid() == 0, reason='root writes into read-only folders')
def test_table_into_a_read_only_folder(tmp_path):
    folder = tmp_path / 'ro'
    folder.mkdir()
    folder.chmod(0o555)
    try:
        got, lines = table_cli(tmp_path, '--output', 'ro/t.yaml')
    finally:
        folder.chmod(0o755)
    assert got == 2 and len(lines) == 1 and '--output: ro cannot be written' in lines[0]


def small_table():
    import numpy as np

    from kdf_control.scheduling.table import LookupTable
    from kdf_sim.models.designs import I3_DESIGN
    grid = np.zeros((2, 2))
    return LookupTable('i3_1l0_turbo', I3_DESIGN, np.array([1000.0, 2000.0]),
                       np.array([0.0, 1.0]), grid, grid, grid.astype(bool), grid, grid)


def test_a_table_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    import yaml

    from kdf_control.scheduling import table as T
    path = tmp_path / 'kdf_table.yaml'
    T.write_table(small_table(), path)
    before = path.read_text()
    real = yaml.safe_dump

    def half_then_interrupted(data, stream, **kwargs):
        stream.write(real(data, **kwargs)[:100])
        raise KeyboardInterrupt
    monkeypatch.setattr(T.yaml, 'safe_dump', half_then_interrupted)
    with pytest.raises(KeyboardInterrupt):
        T.write_table(small_table(), path)
    # A reader (another kdf run in the folder) sees the whole previous table, never half of one.
    assert path.read_text() == before and not no_temporaries(tmp_path)


def test_every_plot_is_whole_or_an_error(tmp_path, monkeypatch):
    import matplotlib.figure

    from kdf_analysis import plots
    from kdf_sim.common.outputs import ResourceError
    samples = [(0.0, {'sim': 1.0}), (1.0, {'sim': 1.5})]
    with pytest.raises(ResourceError, match='/dev/full: cannot be written'):
        plots.memory_plot(samples, ['sim'], 'memory', '/dev/full')
    plots.memory_plot(samples, ['sim'], 'memory', tmp_path / 'memory')  # no .png: this name
    assert (tmp_path / 'memory').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'

    def interrupted(self, stream, **kwargs):
        stream.write(b'\x89PNG half')
        raise KeyboardInterrupt
    monkeypatch.setattr(matplotlib.figure.Figure, 'savefig', interrupted)
    with pytest.raises(KeyboardInterrupt):
        plots.memory_plot(samples, ['sim'], 'memory', tmp_path / 'm.png')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['memory']
    import matplotlib.pyplot as plt
    assert not plt.get_fignums()  # the figure closed all the same


def test_soak_outputs_are_checked_before_the_run(tmp_path):
    (tmp_path / 'kdf-soak.csv').mkdir()
    result = subprocess.run(KDF + ['bench', '--soak', '5'], cwd=tmp_path, capture_output=True,
                            text=True, timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and lines == [
        'kdf: error: --soak: kdf-soak.csv is a folder, not a file'], result.stderr


# --- sizes and counts -------------------------------------------------------------------------

@pytest.mark.parametrize('content, field', [
    ('speed_rpm: {start: 600, stop: 4000, count: 10000}\n  load: {start: 0, stop: 1, count: '
     '10000}', 'table.speed_rpm x load: 10000 x 10000 = 100000000 grid points; at most 100000'),
    ('speed_rpm: {start: 600, stop: 4000, count: 2000}\n  load: {start: 0, stop: 1, count: 11}'
     '\n  points: 100000', 'table.points: 22000 grid points x 100000 angles'),
    ('speed_rpm: {start: 1000, stop: 2000, count: 2.5}', 'table.speed_rpm.count: must be a whole'),
    ('points: 100.5', 'table.points: must be a whole number in [16, 100000], got 100.5'),
    ('workers: 2.5', 'table.workers: must be a whole number in [1, 64], got 2.5'),
    ('workers: 0', 'table.workers: must be in [1, 64], got 0'),
    ('speed_rpm: [a, b]', "table.speed_rpm[0]: must be a number, got 'a'"),
    ('speed_rpm: {start: a, stop: 2000, count: 3}', 'table.speed_rpm.start: must be a number'),
    ('speed_rpm: {start: 1e400, stop: 2000, count: 3}', 'table.speed_rpm.start: must be finite'),
    ('speed_rpm: [[1000, 2000]]', 'table.speed_rpm: must be a list of numbers, not of lists'),
], ids=['10^4 x 10^4 grid', 'angles x grid', 'count 2.5', 'points 100.5', 'workers 2.5',
        'workers 0', 'text in an axis', 'text for a start', 'start 1e400', 'nested list'])
def test_table_sizes_and_counts(content, field, tmp_path):
    config = tmp_path / 'c.yaml'
    config.write_text(f'table:\n  {content}\n')
    started = time.monotonic()
    result = run_kdf(['table', '--config', str(config), '--output', str(tmp_path / 't.yaml')],
                     timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1 and field in lines[0], result.stderr
    # Refused before any work (the work would take hours): the bound only has to tell those
    # apart, with room for a loaded machine's start-up.
    assert time.monotonic() - started < 30.0 and not (tmp_path / 't.yaml').exists()


@pytest.mark.parametrize('args, field', [
    (['--speed-rpm', '800', '4000', '1000', '--load', '1', '--load', '0.5', '--load', '0.2'],
     '3 loads x 5 devices x 1000 speeds = 15000 steady states; at most 10000'),
    (['--speed-rpm', '800', '4000', '10.5'], '--speed-rpm COUNT: must be a whole number'),
    (['--workers', '0'], '--workers: must be in [1, 64], got 0'),
    (['--device', 'none', '--engine', 'mendes2008_6cyl', '--load', '1', '--load', '0.5'],
     '--load: the crankshaft check (--device none) takes one load'),
    (['--plot', '/proc/sys/x.png'], '--plot: /proc/sys cannot be written'),
    (['--plot', '.'], '--plot: . is a folder, not a file'),
    (['--campbell', 'kdf_sweep.png'], '--campbell: kdf_sweep.png is the --plot file itself'),
    (['--campbell', '/proc/version/c.png'], '--campbell: /proc/version is a file'),
], ids=['loads x devices x speeds', 'count 10.5', 'workers 0', 'chain with two loads',
        'plot not writable', 'plot a folder', 'campbell the plot', 'campbell folder a file'])
def test_sweep_sizes_and_outputs(args, field, tmp_path):
    result = subprocess.run(KDF + ['sweep', '--no-progress', *args], cwd=tmp_path,
                            capture_output=True, text=True, timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1 and field in lines[0], result.stderr
    assert list(tmp_path.iterdir()) == []


def test_run_out_is_checked_before_the_table(tmp_path):
    (tmp_path / 'file').write_text('')
    (tmp_path / 'out' / 'kdf_runup.png').mkdir(parents=True)
    for out, field in (('file', '--out: file is a file, not a folder'),
                       ('out', '--out: out/kdf_runup.png is a folder, not a file'),
                       ('/proc/sys', '--out: /proc/sys cannot be written (no permission)')):
        result = subprocess.run(KDF + ['run', '--out', out, '--no-progress'], cwd=tmp_path,
                                capture_output=True, text=True, timeout=60)
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert result.returncode == 2 and lines == [f'kdf: error: {field}'], result.stderr
    assert sorted(p.name for p in (tmp_path / 'out').iterdir()) == ['kdf_runup.png']


def test_the_worker_entry_ignores_ctrl_c():
    from kdf_sim.common import batch
    script = ('import os, signal; from kdf_sim.common import batch; '
              'batch._worker_start(os.getppid()); '
              'print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN, '
              'signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                         timeout=30)
    assert out.stdout.split() == ['True', 'True'], out.stderr
    assert batch.JOIN_TIMEOUT <= 1.0
