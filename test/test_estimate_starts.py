"""`kdf estimate BAG --starts N`: the fits from N starts on local processes or a Dask cluster,
the same as ``rig.starts`` called directly, its start 0 the fit of `--starts 1` (which takes no
scheduler); bad --starts, --seed, --workers and scheduler are one line before the work;
Ctrl-C and SIGTERM end the fits and write nothing."""
import contextlib
import io
import json
import signal
import time

import pytest
import test_cluster
import yaml

from harness import start_kdf, stop
from kdf_analysis.rig import fit
from kdf_analysis.rig.recording import RigBagWriter, read_rig_bag
from kdf_analysis.rig.starts import estimate_starts, spread_starts
from kdf_sim.rig import model as R

HIDDEN = {'coupling_stiffness': 1.2e4, 'coupling_damping': 3.0}
NAMES = list(HIDDEN)
RUNS = 5  # model runs a fit: a step from each start, the Jacobians included
FIT = ['--fit', *NAMES, '--max-evaluations', str(RUNS), '--starts', '3']

dask_cluster = test_cluster.dask_cluster  # two worker processes of one thread each


def kdf(*args, env=None):
    """(exit code, stdout, stderr) of `kdf ARGS` run in this process."""
    from kdf_analysis.app.main import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            pytest.MonkeyPatch.context() as patch:
        for name, value in (env or {}).items():
            patch.setenv(name, value)
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """A noisy rig recording, 1 s at 600 rpm then up to 1200 rpm in 1 s, at 2 kHz."""
    rig = R.DEFAULT_RIG.with_values(**HIDDEN)
    signals = R.simulate(rig, R.SpeedSchedule.ramp(600.0, 1200.0, 1.0, hold=1.0), 2.0, 2000.0,
                         noise=True, seed=1)
    path = tmp_path_factory.mktemp('rig') / 'bag'
    with RigBagWriter(path, 'mcap', rig.eccentricity, rig.phase) as writer:
        writer.write(signals, rig.design.geometry.r_pg)
    return path


@pytest.fixture(scope='module')
def local(bag, tmp_path_factory):
    """(report, parameter file's text, stderr) of `kdf estimate --starts 3 --workers 2
    --json`."""
    out = tmp_path_factory.mktemp('local') / 'fitted.yaml'
    code, stdout, err = kdf('estimate', bag, *FIT, '--workers', '2', '--json', '--out', out)
    assert code == 0, err
    return json.loads(stdout), out.read_text(), err


def test_the_command_is_the_library_called_directly(bag, local):
    report, text, err = local
    rec = fit.recording(read_rig_bag(bag))
    starts = spread_starts(R.DEFAULT_RIG, NAMES, 3, seed=0)
    fitted, expected = estimate_starts(rec, starts, NAMES, RUNS, workers=1)
    assert report['fitted'] == expected['fitted'] and report['starts'] == expected['starts']
    assert report['best_start'] == expected['best_start']
    assert yaml.safe_load(text)['rig'] == {n: float(getattr(fitted, n))
                                           for n in yaml.safe_load(text)['rig']}
    assert f"# best of 3 starts: start {report['best_start']}" in text
    # The best is the start of least final cost; the starts spread within the bounds.
    costs = [one['cost_final'] for one in report['starts']]
    assert report['cost_final'] == min(costs) == costs[report['best_start']]
    for one in report['starts'][1:]:
        assert all(R.BOUNDS[n][0] <= v <= R.BOUNDS[n][1] for n, v in one['start'].items())
        assert one['start'] != report['starts'][0]['start']
    assert 'kdf estimate: 100% (3/3 fits' in err  # progress in fits


def test_start_0_is_the_fit_of_one_start_which_takes_no_scheduler(bag, local, tmp_path):
    out = tmp_path / 'one.yaml'
    # --starts 1 fits here, as before --starts: the variable (an address that is none) unread.
    code, stdout, err = kdf('estimate', bag, *FIT[:-2], '--json', '--no-progress', '--out', out,
                            env={'KDF_DASK_SCHEDULER': 'host-without-port'})
    assert code == 0, err
    one = json.loads(stdout)
    assert 'starts' not in one and 'best_start' not in one
    first = local[0]['starts'][0]
    assert first['start'] == {n: v['start'] for n, v in one['fitted'].items()}
    assert first['fitted'] == {n: v['estimate'] for n, v in one['fitted'].items()}
    assert first['cost_final'] == one['cost_final'] and first['status'] == one['status']
    assert 'best of' not in out.read_text()


def test_the_fits_on_a_cluster_are_the_local_ones(dask_cluster, bag, local, tmp_path):
    from kdf_analysis.app.estimate import print_starts
    address, client = dask_cluster
    out = tmp_path / 'fitted.yaml'
    with test_cluster.get_task_stream(client) as stream:
        code, stdout, err = kdf('estimate', bag, *FIT, '--no-progress', '--out', out,
                                env={'KDF_DASK_SCHEDULER': address})
    assert code == 0, err
    assert len(test_cluster.tasks_of(stream, '_fit')) == 3  # a task per start
    assert out.read_text() == local[1]  # every value to the last digit written
    lines = io.StringIO()
    with contextlib.redirect_stdout(lines):
        print_starts(local[0])
    expected = lines.getvalue().splitlines()
    assert stdout.splitlines()[:4] == expected and len(expected) == 4
    assert expected[-1] == f"best: start {local[0]['best_start']} of 3"
    for i, one in enumerate(local[0]['starts']):  # a line a start: values, cost, status
        assert expected[i].startswith(f'start {i}: coupling_stiffness ')
        assert f"cost {one['cost_final']:.4g}" in expected[i] and one['status'] in expected[i]


@pytest.mark.parametrize('options, env, line', [
    (['--starts', '0'], {}, '--starts: must be in [1, 1000], got 0'),
    (['--starts', '1001'], {}, '--starts: must be in [1, 1000], got 1001'),
    (['--starts', '2.5'], {}, "--starts: invalid int value: '2.5'"),
    (['--starts', '2', '--seed', '-1'], {}, '--seed: must be in [0, '),
    (['--starts', '2', '--workers', '0'], {}, '--workers: must be in [1, 64], got 0'),
    (['--starts', '2'], {'KDF_DASK_SCHEDULER': 'host-without-port'},
     "KDF_DASK_SCHEDULER: 'host-without-port' is not the address of a Dask scheduler")])
def test_bad_options_of_the_starts_are_one_line_before_the_work(tmp_path, options, env, line):
    code, out, err = kdf('estimate', tmp_path / 'no-bag', *options, '--out',
                         tmp_path / 'fitted.yaml', env=env)
    lines = err.strip().splitlines()
    assert code == 2 and out == '' and len(lines) == 1 and line in lines[0], err
    assert list(tmp_path.iterdir()) == []


def children(pid):
    """The pids of the child processes of ``pid``."""
    with contextlib.suppress(OSError):
        with open(f'/proc/{pid}/task/{pid}/children') as listing:
            return [int(p) for p in listing.read().split()]
    return []


def running(pid):
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            return stat.read().rpartition(')')[2].split()[0] != 'Z'
    except OSError:
        return False


@pytest.mark.parametrize('sig, code, line', [(signal.SIGINT, 130, 'kdf: interrupted'),
                                             (signal.SIGTERM, 143, 'kdf: stopped (SIGTERM)')])
def test_a_signal_during_the_fits_writes_nothing_and_ends_the_workers(bag, tmp_path, sig, code,
                                                                      line):
    fitted = tmp_path / 'fitted.yaml'
    # Fits that take minutes: three parameters, one of them the backlash, 10000 runs each.
    process = start_kdf(['estimate', str(bag), '--starts', '4', '--workers', '2', '--fit',
                         'coupling_stiffness', 'backlash', 'mesh_stiffness',
                         '--max-evaluations', '10000', '--out', str(fitted), '--no-progress'],
                        0, tmp_path)
    deadline = time.monotonic() + 120
    while len(children(process.pid)) < 2 and time.monotonic() < deadline \
            and process.poll() is None:
        time.sleep(0.1)
    workers = children(process.pid)
    assert len(workers) == 2, stop(process)
    time.sleep(1.0)  # the fits under way
    result, out, err = stop(process, sig)
    assert result == code and err.strip().splitlines() == [line], err
    assert out == '' and not fitted.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name != 'ros_log'] == []
    assert not any(running(pid) for pid in workers)  # ended with the command
