"""Hostile input to the test-rig commands (`kdf rig`, `kdf estimate`, `kdf validate-rig`): every
option bounded against the others, rig parameter files with extreme values, rig recordings
with values no rig records, fits that the recording cannot determine, outputs checked before
the work and written whole, Ctrl-C and SIGTERM. Each case: its exit code, one line on stderr
naming the field, and nothing half-written left behind (`pytest -s` prints the lines)."""
import dataclasses
import json
import math
import os
import signal
import time

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness import start_kdf, stop, write_bag
from kdf_analysis.app import main as cli
from kdf_analysis.app import rig as rig_app
from kdf_analysis.rig import fit as rig_fit
from kdf_analysis.rig import recording
from kdf_analysis.rig.recording import RigBagWriter, read_rig_bag
from kdf_sim.common.validation import InputError
from kdf_sim.rig import model as R

# A stiff mesh on a light carrier: stable at 600 rpm for no step kdf rig allows by default.
STIFF = {'mesh_stiffness': 1e9, 'carrier_inertia': 1e-4}
HIDDEN = {'coupling_stiffness': 11500.0, 'coupling_damping': 3.2, 'carrier_friction': 4.0}


def strict(text):
    """The JSON ``text`` read as strict JSON (no NaN or Infinity)."""
    def refuse(constant):
        raise ValueError(f'not JSON: {constant}')
    return json.loads(text, parse_constant=refuse)


def kdf(capsys, *args):
    """(exit code, stdout, the lines on stderr) of ``kdf ARGS`` run in this process."""
    capsys.readouterr()  # what the test printed so far
    saved = os.dup(1)  # a failure of the machine points the process's stdout at /dev/null
    try:
        code = cli.main([str(a) for a in args] + ['--no-progress'])
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    out, err = capsys.readouterr()
    return code, out, err.strip().splitlines()


def one_line(lines, code, expected_code, field):
    assert code == expected_code, lines
    assert len(lines) == 1, lines
    assert field in lines[0] and 'Traceback' not in lines[0], lines
    assert 'internal error' not in lines[0] and len(lines[0]) < 600, lines
    print(lines[0])


def leftovers(folder):
    """Everything kdf left in ``folder`` but the inputs a test put there (names starting
    with 'in-')."""
    return sorted(p.name for p in folder.iterdir() if not p.name.startswith('in-'))


def wait_for_the_model(process, timeout=60.0):
    """Waits until ``process`` has loaded numba (which kdf loads where a rig command starts
    its model), and a second more."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        try:
            if 'llvmlite' in open(f'/proc/{process.pid}/maps').read():
                break
        except OSError:
            pass
        time.sleep(0.1)
    time.sleep(1.0)


def params(folder, values, name='in-params.yaml'):
    path = folder / name
    path.write_text(yaml.safe_dump({'rig': values}))
    return path


@pytest.fixture(scope='module')
def signals():
    """3 s of the rig with the hidden values, 1 s at 700 rpm then up to 1400 rpm in 2 s, at
    5 kHz: what a recording holds, to be spoiled."""
    rig = R.DEFAULT_RIG.with_values(**HIDDEN)
    return R.simulate(rig, R.SpeedSchedule.ramp(700.0, 1400.0, 2.0, 1.0), 3.0, 5000.0)


def write_recording(path, signals, spoil=lambda s: None, eccentricity=0.004, phase=0.0):
    """A rig bag of ``signals`` after ``spoil(copy)``."""
    spoiled = {k: v.copy() for k, v in signals.items()}
    spoil(spoiled)
    with RigBagWriter(path, 'mcap', eccentricity, phase) as writer:
        writer.write(spoiled, R.DEFAULT_RIG.design.geometry.r_pg)
    return path


@pytest.fixture(scope='module')
def bag(tmp_path_factory, signals):
    return write_recording(tmp_path_factory.mktemp('rig') / 'in-bag', signals)


# kdf rig: options against their ranges and each other (the bag never made).
RIG_OPTIONS = [
    (['--step', '0.1'], '--step'),  # the example: a division by zero and an empty bag
    (['--step', '1e-9'], '--step'),  # 10^10 steps a second of rig time: a hang
    (['--step', 'nan'], '--step'),
    (['--step', '5e-4', '--sample-rate', '1000'], '--step'),  # diverges (the tooth contact)
    (['--step', '3e-4'], '--step'),  # longer than the sample period at 5 kHz
    (['--sample-rate', '0'], '--sample-rate'),
    (['--sample-rate', '-5'], '--sample-rate'),
    (['--sample-rate', '1e9'], '--sample-rate'),
    (['--sample-rate', 'inf'], '--sample-rate'),
    (['--duration', '0'], '--duration'),  # was taken as "the default"
    (['--duration', '-1'], '--duration'),
    (['--duration', '1e9'], '--duration'),
    (['--duration', '1e5', '--sample-rate', '1e6'], '--duration'),  # 10^11 integration steps
    (['--settle', '-1'], '--settle'),
    (['--settle', '1e9'], '--settle'),
    (['--seed', '-1', '--noise'], '--seed'),  # a numpy traceback
    (['--seed', str(2 ** 70), '--noise'], '--seed'),
    (['--speed-rpm', '0'], '--speed-rpm'),
    (['--speed-rpm', 'nan'], '--speed-rpm'),
    (['--speed-rpm', '1e9'], '--speed-rpm'),
    (['--speed-rpm', '800', '--ramp', '600', '900'], '--speed-rpm'),  # the ramp was ignored
    (['--ramp', '1500', 'nan'], '--ramp'),
    (['--ramp', '10', '600'], '--ramp'),
    (['--hold', '-1'], '--hold'),
    (['--ramp-time', '0'], '--ramp-time'),
    (['--phase', '1e300'], 'rig.phase'),  # a complex division by zero in the model
    (['--phase', '90'], 'rig.phase'),  # degrees for radians
    (['--eccentricity', '-0.001'], 'rig.eccentricity'),
    (['--storage', 'zip'], '--storage'),
]


@pytest.mark.parametrize('options, field', RIG_OPTIONS, ids=[' '.join(o) for o, _ in RIG_OPTIONS])
def test_rig_options_out_of_range_are_one_line_and_leave_no_bag(capsys, tmp_path, options, field):
    duration = [] if '--duration' in options else ['--duration', '0.2']
    code, _, lines = kdf(capsys, 'rig', *options, *duration, '--bag', tmp_path / 'bag')
    one_line(lines, code, 2, field)
    assert leftovers(tmp_path) == []


RIG_FILES = [
    ({'torque_limit': 1e300}, 'rig.torque_limit'),
    ({'slip_speed': 1e300}, 'rig.slip_speed'),
    ({'slip_speed': 0.0}, 'rig.slip_speed'),
    ({'phase': 90.0}, 'rig.phase'),
    ({'drive_inertia': 1e308}, 'rig.drive_inertia'),
    ({'backlash': -1e-5}, 'rig.backlash'),
    (STIFF, '--step'),  # diverges in the settling
]


@pytest.mark.parametrize('values, field', RIG_FILES, ids=[str(v) for v, _ in RIG_FILES])
def test_rig_parameter_files_with_extreme_values(capsys, tmp_path, values, field):
    code, _, lines = kdf(capsys, 'rig', '--params', params(tmp_path, values), '--duration', 0.2,
                         '--speed-rpm', 6000, '--bag', tmp_path / 'bag')
    one_line(lines, code, 2, field)
    assert leftovers(tmp_path) == []


def test_a_recording_that_diverges_is_removed_and_the_rerun_works(capsys, tmp_path):
    # Without settling the model runs away in the first chunk, after the bag was opened: at
    # the largest step the sample rate allows the stiff mesh mode is far beyond RK4's
    # stability (at the default step it is near the limit, and how soon rounding noise grows
    # to an overflow then depends on the compiled code).
    bag = tmp_path / 'bag'
    code, _, lines = kdf(capsys, 'rig', '--params', params(tmp_path, STIFF), '--settle', 0,
                         '--speed-rpm', 6000, '--duration', 0.5, '--step', 2e-4, '--bag', bag)
    one_line(lines, code, 2, '--step')
    assert 'diverged at t = 0 s' in lines[0] and leftovers(tmp_path) == []
    code, out, lines = kdf(capsys, 'rig', '--speed-rpm', 600, '--duration', 0.2, '--bag', bag,
                           '--json')
    assert code == 0 and strict(out)['samples'] == 1000
    assert len(read_rig_bag(bag)['time']) == 1000


def test_a_full_disk_while_recording_leaves_no_bag(capsys, tmp_path, monkeypatch):
    writes = []

    def write(self, signals, r_pg, start_s=0.0):
        writes.append(1)
        if len(writes) == 3:
            raise OSError(28, 'No space left on device')
    monkeypatch.setattr(RigBagWriter, 'write', write)
    code, _, lines = kdf(capsys, 'rig', '--speed-rpm', 600, '--duration', 1, '--bag',
                         tmp_path / 'bag')
    one_line(lines, code, 1, 'No space left on device')
    assert lines[0].startswith('kdf: error: --bag: ') and leftovers(tmp_path) == []


def test_a_disk_without_room_for_the_recording_is_refused_before_the_work(capsys, tmp_path,
                                                                          monkeypatch):
    usage = rig_app.shutil.disk_usage(tmp_path)
    monkeypatch.setattr(rig_app.shutil, 'disk_usage',
                        lambda path: usage._replace(free=10_000_000))
    started = time.monotonic()
    code, _, lines = kdf(capsys, 'rig', '--duration', 600, '--bag', tmp_path / 'bag')
    one_line(lines, code, 1, 'GB free')
    assert time.monotonic() - started < 5 and leftovers(tmp_path) == []


@pytest.mark.parametrize('bag_name', ['file/sub', '', 'exists'])
def test_a_bag_path_that_cannot_be_a_new_folder(capsys, tmp_path, bag_name):
    (tmp_path / 'file').write_text('x')
    (tmp_path / 'exists').mkdir()
    code, _, lines = kdf(capsys, 'rig', '--duration', 0.1, '--bag',
                         tmp_path / bag_name if bag_name else '')
    one_line(lines, code, 2, '--bag')
    assert leftovers(tmp_path) == ['exists', 'file'] and not any((tmp_path / 'exists').iterdir())


@pytest.mark.parametrize('sig, code, line', [(signal.SIGINT, 130, 'kdf: interrupted'),
                                             (signal.SIGTERM, 143, 'kdf: stopped (SIGTERM)')],
                         ids=['SIGINT', 'SIGTERM'])
def test_a_signal_in_a_long_settling_stops_at_once_and_leaves_no_bag(tmp_path, sig, code, line):
    # 1000 s of settling: 15 s and more of one compiled call before; now pieces of 0.1 s.
    process = start_kdf(['rig', '--settle', '1000', '--bag', str(tmp_path / 'bag'),
                         '--no-progress'], 0, tmp_path)
    wait_for_the_model(process)
    time.sleep(1.0)
    signalled = time.monotonic()
    result, out, err = stop(process, sig)
    assert time.monotonic() - signalled < 3.0
    assert result == code and err.strip().splitlines() == [line], err
    print(err.strip())
    assert not (tmp_path / 'bag').exists() and out == ''


def test_modes_name_their_options(capsys, tmp_path):
    (tmp_path / 'folder').mkdir()
    for options, field in ((['--campbell', tmp_path / 'folder'], '--campbell'),
                           (['--campbell', tmp_path / 'in-x' / 'sub.png'], '--campbell'),
                           (['--speed-rpm', '1e9'], '--speed-rpm')):
        (tmp_path / 'in-x').write_text('x')
        code, _, lines = kdf(capsys, 'rig', '--modes', *options)
        one_line(lines, code, 2, field)
    assert leftovers(tmp_path) == ['folder']


def test_modes_at_a_high_speed_meet_the_coupling_mode_not_the_speed_controller(capsys, tmp_path):
    # At 6000 rpm the speed controller's slow mode oscillates (0.65 Hz): the orders met it at
    # 26 rpm.
    code, out, _ = kdf(capsys, 'rig', '--modes', '--speed-rpm', 6000, '--json', '--campbell',
                       tmp_path / 'c.png')
    result = strict(out)
    assert code == 0 and result['eigenfrequencies_hz'][0] < 1.0
    assert result['resonance_speeds_rpm']['3'] == pytest.approx(1100, rel=0.02)


# Recordings with what no rig records, for kdf estimate and kdf validate-rig.
def _set(name, index, value):
    def spoil(s):
        s[name][index] = value
    return spoil


BAD_RECORDINGS = {
    'torque NaN': (_set('torque_sensor', 100, math.nan), {},
                   '/rig/measurements.torque_sensor_torque'),
    'torque 1e305': (_set('torque_sensor', slice(None), 1e305), {},
                     '/rig/measurements.torque_sensor_torque'),
    'angle NaN': (_set('carrier_angle', 3, math.nan), {}, '/rig/measurements.carrier_angle'),
    'set-point 0': (_set('speed_setpoint', slice(None), 0.0), {},
                    '/rig/measurements.speed_setpoint'),
    'set-point inf': (_set('speed_setpoint', 500, math.inf), {},
                      '/rig/measurements.speed_setpoint'),
    'one stamp': (_set('time', slice(None), 0.5), {}, '/rig/measurements.header.stamp'),
    'a gap': (lambda s: s['time'].__setitem__(slice(7000, None), s['time'][7000:] + 1.0), {},
              '/rig/measurements.header.stamp'),
    '5 Hz': (lambda s: s['time'].__setitem__(slice(None), s['time'] * 1000), {},
             '/rig/measurements.header.stamp'),
    'e 0.1 m': (lambda s: None, {'eccentricity': 0.1}, '/rig/measurements.eccentricity'),
    'phase 1e300': (lambda s: None, {'phase': 1e300}, '/rig/measurements.phase'),
    'no torque': (_set('torque_sensor', slice(None), 0.0), {},
                  '/rig/measurements.torque_sensor_torque'),
    'no ramp': (_set('speed_setpoint', slice(None), 700 * math.pi / 30), {}, 'BAG'),
}


@pytest.mark.parametrize('case', list(BAD_RECORDINGS))
def test_recordings_no_rig_makes_are_one_line(capsys, tmp_path, signals, case):
    spoil, setting, field = BAD_RECORDINGS[case]
    bag = write_recording(tmp_path / 'in-bag', signals, spoil, **setting)
    for command, out in (('estimate', tmp_path / 'fitted.yaml'),
                         ('validate-rig', tmp_path / 'fig')):
        code, _, lines = kdf(capsys, command, bag, '--out', out)
        one_line(lines, code, 2, field)
        assert leftovers(tmp_path) == []


def test_a_bag_without_rig_measurements_or_too_long_is_one_line(capsys, tmp_path, bag,
                                                                monkeypatch):
    from rosbags.rosbag2 import StoragePlugin
    other = write_bag(tmp_path / 'in-other', StoragePlugin.MCAP, seconds=0.3)
    code, _, lines = kdf(capsys, 'estimate', other, '--out', tmp_path / 'f.yaml')
    one_line(lines, code, 2, '/rig/measurements')
    monkeypatch.setattr(recording, 'MAX_SAMPLES', 1000)  # the bag holds 15000
    code, _, lines = kdf(capsys, 'estimate', bag, '--out', tmp_path / 'f.yaml')
    one_line(lines, code, 2, 'more than')
    assert leftovers(tmp_path) == []


ESTIMATE_OPTIONS = [
    (['--fit', 'coupling_stiffness', 'coupling_stiffness'], '--fit'),  # infinite intervals
    (['--fit', 'spring'], '--fit'),
    (['--fit', 'torque_limit'], '--fit'),  # a parameter, but not one a fit may move
    (['--fit', 'x' * 5000], '--fit'),  # echoed whole before
    (['--max-evaluations', '0'], '--max-evaluations'),  # a scipy traceback
    (['--max-evaluations', '-5'], '--max-evaluations'),
    (['--max-evaluations', '100000000'], '--max-evaluations'),
    (['--max-evaluations', '2', '--fit', 'backlash', 'carrier_friction'], '--max-evaluations'),
]


@pytest.mark.parametrize('options, field', ESTIMATE_OPTIONS,
                         ids=[' '.join(o)[:40] for o, _ in ESTIMATE_OPTIONS])
def test_estimate_options_are_checked_before_the_work(capsys, tmp_path, bag, options, field):
    started = time.monotonic()
    code, _, lines = kdf(capsys, 'estimate', bag, '--out', tmp_path / 'fitted.yaml', *options)
    one_line(lines, code, 2, field)
    assert time.monotonic() - started < 2 and leftovers(tmp_path) == []


def test_outputs_are_checked_before_the_work(capsys, tmp_path, bag):
    (tmp_path / 'in-file').write_text('x')
    (tmp_path / 'in-folder').mkdir()
    cases = ((['estimate', bag, '--out', tmp_path / 'in-folder'], '--out'),
             (['estimate', bag, '--out', tmp_path / 'in-file' / 'fitted.yaml'], '--out'),
             (['validate-rig', bag, '--out', tmp_path / 'in-file'], '--out'),
             (['validate-rig', bag, '--out', tmp_path / 'in-file' / 'fig'], '--out'),
             (['validate-rig', bag, '--trace-length', 'nan', '--out', tmp_path / 'f'],
              '--trace-length'))
    for args, field in cases:
        started = time.monotonic()
        code, _, lines = kdf(capsys, *args)
        one_line(lines, code, 2, field)
        assert time.monotonic() - started < 2
    assert leftovers(tmp_path) == [] and not any((tmp_path / 'in-folder').iterdir())


def test_a_model_that_diverges_is_one_line_naming_params(capsys, tmp_path, bag):
    path = params(tmp_path, STIFF)
    for command, out in (('estimate', tmp_path / 'fitted.yaml'),
                         ('validate-rig', tmp_path / 'fig')):
        code, _, lines = kdf(capsys, command, bag, '--params', path, '--out', out)
        one_line(lines, code, 2, '--params')
        assert leftovers(tmp_path) == []


def test_a_parameter_the_recording_does_not_determine_is_flagged(capsys, tmp_path, bag):
    # Without the speed controller's gains its filter has no effect at all: the fit cannot
    # determine the filter's cutoff (before: an interval of [-inf, inf] and nothing said).
    start = params(tmp_path, {'speed_kp': 0.0, 'speed_ki': 0.0})
    fitted = tmp_path / 'fitted.yaml'
    code, out, lines = kdf(capsys, 'estimate', bag, '--params', start, '--fit', 'filter_cutoff',
                           'coupling_stiffness', '--max-evaluations', 8, '--out', fitted,
                           '--json')
    report = strict(out)
    assert code == 0 and lines == [] and not report['identifiable']
    cutoff = report['fitted']['filter_cutoff']
    assert not cutoff['identifiable'] and cutoff['sd'] is None and cutoff['ci95'] is None
    assert 'no effect' in cutoff['why']
    assert report['fitted']['coupling_stiffness']['identifiable']
    assert report['evaluations'] <= 8
    written = yaml.safe_load(fitted.read_text())['rig']
    assert written['filter_cutoff'] == 10.0 and 'not determined' in fitted.read_text()
    assert leftovers(tmp_path) == ['fitted.yaml']
    code, out, lines = kdf(capsys, 'estimate', bag, '--params', start, '--fit', 'filter_cutoff',
                           '--max-evaluations', 4, '--out', fitted)
    assert code == 0 and 'not determined' in out and 'not identifiable' in out


def test_intervals_name_parameters_that_cannot_be_told_apart():
    jac = np.array([[1.0, 2.0, 0.5], [2.0, 4.0, -1.0], [0.5, 1.0, 3.0]])  # column 2 = 2 column 1
    sd, why = rig_fit.intervals(jac, 1e-6, np.ones(3), ['a', 'b', 'c'])
    assert why[2] is None and math.isfinite(sd[2])
    flagged = [w for w in why[:2] if w]
    assert len(flagged) == 1 and 'cannot be told apart from' in flagged[0]
    sd, why = rig_fit.intervals(np.array([[1.0], [0.0]]), 4.0, np.array([1.0]), ['a'])
    assert 'wider than the estimate' in why[0]


def test_the_budget_of_model_runs_holds_jacobians_included(capsys, tmp_path, bag):
    # Before: --max-evaluations 5 ran the model 10 times (scipy does not count Jacobian runs).
    code, out, _ = kdf(capsys, 'estimate', bag, '--fit', 'backlash', '--max-evaluations', 5,
                       '--out', tmp_path / 'f.yaml', '--json')
    report = strict(out)
    assert code == 0 and 1 < report['evaluations'] <= 5


def test_a_ramp_down_is_compared_at_the_right_speeds(signals):
    # np.interp needs rising speeds: along a ramp down the model's order cuts were read at
    # the wrong speeds, and a fit compared nonsense.
    truth = R.DEFAULT_RIG.with_values(**HIDDEN)
    down = R.simulate(truth, R.SpeedSchedule.ramp(1400.0, 700.0, 2.0, 1.0), 3.0, 5000.0)
    data = {'time': down['time'], 'torque_sensor_torque': down['torque_sensor'],
            'eccentricity': np.full(down['time'].size, 0.004),
            'phase': np.zeros(down['time'].size)}
    data.update({k: down[k] for k in recording.FIELDS if k in down})
    rec = rig_fit.recording(data)
    residuals = rig_fit.Comparison(rec).residuals(rig_fit.simulate(rec, truth))
    assert np.sqrt(np.mean(residuals ** 2)) < 1e-3


def test_validate_rig_writes_strict_json(capsys, tmp_path, bag):
    # Without the speed controller the model's order cuts are flat: correlations NaN, which
    # fig9.json held as NaN (not JSON) and a RuntimeWarning on stderr.
    start = params(tmp_path, {'speed_kp': 0.0, 'speed_ki': 0.0})
    code, out, lines = kdf(capsys, 'validate-rig', bag, '--params', start, '--out',
                           tmp_path / 'fig', '--json')
    assert code == 0 and lines == []
    assert strict(out)['orders'][0]['correlation'] is None
    assert strict((tmp_path / 'fig' / 'fig9.json').read_text())['trace']['correlation'] > 0.9
    assert sorted(p.name for p in (tmp_path / 'fig').iterdir()) == ['fig9.json', 'fig9.png']


@pytest.mark.parametrize('sig, code, line', [(signal.SIGINT, 130, 'kdf: interrupted'),
                                             (signal.SIGTERM, 143, 'kdf: stopped (SIGTERM)')],
                         ids=['SIGINT', 'SIGTERM'])
def test_a_signal_during_a_fit_writes_no_parameter_file(tmp_path, bag, sig, code, line):
    fitted = tmp_path / 'fitted.yaml'
    process = start_kdf(['estimate', str(bag), '--max-evaluations', '10000', '--fit',
                         'coupling_stiffness', 'backlash', 'mesh_stiffness', '--out', str(fitted),
                         '--no-progress'], 0, tmp_path)
    wait_for_the_model(process)
    time.sleep(1.0)
    result, out, err = stop(process, sig)
    assert result == code and err.strip().splitlines() == [line], err
    assert out == '' and not fitted.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name != 'ros_log'] == []


# Property-based: any values for the rig's parameters and kdf rig's options are either taken
# or refused with an InputError, never anything else.
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, -0.0, 1e-300, -1.0, 1e308, 2.0 ** 63]),
                    st.integers(-10 ** 20, 10 ** 20))
FIELDS = [f.name for f in dataclasses.fields(R.RigParameters) if f.name != 'design']


@settings(max_examples=300, deadline=None, database=None)
@given(st.dictionaries(st.sampled_from(FIELDS), NUMBERS, min_size=1, max_size=4))
def test_fuzz_rig_parameters_are_taken_or_refused_in_one_line(values):
    try:
        rig = R.DEFAULT_RIG.with_values(**values)
    except InputError as error:
        assert error.field.startswith('rig.') and '\n' not in str(error)
        return
    assert all(math.isfinite(getattr(rig, name)) for name in FIELDS)
    assert abs(rig.phase) <= 2 * math.pi and rig.torque_limit <= 1e5


class Args:
    """kdf rig's options, as argparse gives them."""

    def __init__(self, **values):
        self.__dict__.update(speed_rpm=None, ramp=None, hold=None, ramp_time=None,
                             duration=None, sample_rate=5000.0, step=None, settle=1.0, seed=0)
        self.__dict__.update(values)


@settings(max_examples=300, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.fixed_dictionaries({}, optional={
    'speed_rpm': NUMBERS, 'ramp': st.tuples(NUMBERS, NUMBERS), 'hold': NUMBERS,
    'ramp_time': NUMBERS, 'duration': NUMBERS, 'sample_rate': NUMBERS, 'step': NUMBERS,
    'settle': NUMBERS, 'seed': st.integers(-10 ** 20, 10 ** 20)}))
def test_fuzz_rig_options_are_bounded_or_refused(options):
    args = Args(**options)
    try:
        schedule, duration = rig_app.schedule_of(args)
        rate, step, settle, _ = rig_app.run_options(args, duration)
    except InputError as error:
        assert error.field.startswith('--') and '\n' not in str(error)
        return
    # What passes is work the model can do: a bounded number of steps, each within a sample.
    assert 0 < duration <= rig_app.MAX_DURATION and 10 <= rate <= 1e6
    assert 1e-7 <= step <= 1.0 / rate * (1 + 1e-9)
    assert (settle + duration) / step <= rig_app.MAX_STEPS
    assert all(30 <= n <= 6000 for n in schedule.speed_rpm)


@settings(max_examples=200, deadline=None, database=None)
@given(st.sampled_from(('time',) + recording.FIELDS), st.integers(0, 199), NUMBERS)
def test_fuzz_a_recording_value_is_taken_or_refused(name, index, value):
    t = np.arange(1, 201) / 5000.0
    data = {key: np.zeros(200) for key in recording.FIELDS}
    data.update(time=t, speed_setpoint=np.full(200, 60.0), eccentricity=np.full(200, 0.004))
    try:
        data[name][index] = value
    except OverflowError:
        return  # not a double: a message cannot hold it
    try:
        recording.check_recording(data, 'bag')
    except InputError as error:
        assert error.field.startswith('/rig/measurements.') and '\n' not in str(error)
        return
    assert all(np.isfinite(v).all() for v in data.values())
