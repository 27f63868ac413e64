"""`kdf rig` recordings (MCAP read by an independent MCAP reader, sqlite3), interrupted
recordings, the modes, and order tracking of a rig bag."""
import json
import signal
import sqlite3
import time

import numpy as np
import pytest

from harness import run_kdf, start_kdf, stop
from kdf_analysis.rig.recording import read_rig_bag


def mcap_messages(bag):
    """{topic: decoded messages} of the bag's MCAP file, read with the mcap library."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    messages = {}
    (path,) = bag.glob('*.mcap')
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append(decoded)
    return messages


def wait_for_recording(bag, size, timeout=60.0):
    """Waits until the bag's MCAP file holds ``size`` bytes (or ``timeout`` s pass)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not (list(bag.glob('*.mcap'))
                                               and next(bag.glob('*.mcap')).stat().st_size > size):
        time.sleep(0.2)


def test_a_rig_bag_is_read_by_an_independent_mcap_reader(tmp_path):
    bag = tmp_path / 'bag'
    result = run_kdf(['rig', '--speed-rpm', '600', '--duration', '0.5', '--bag', str(bag),
                      '--json', '--no-progress'])
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary['samples'] == 2500 and summary['messages'] == 5000
    assert not summary['interrupted']
    messages = mcap_messages(bag)
    assert {t: len(m) for t, m in messages.items()} == {'/joint_states': 2500,
                                                        '/rig/measurements': 2500}
    first = messages['/rig/measurements'][0]
    assert first.eccentricity == pytest.approx(0.004)
    assert first.speed_setpoint == pytest.approx(600 * 3.141592653589793 / 30)
    assert list(messages['/joint_states'][0].name) == ['stand_flywheel', 'carrier', 'planet',
                                                       'flywheel']
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
              for m in messages['/rig/measurements']]
    assert stamps[0] == pytest.approx(2e-4)
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    # The torque sensor of the rig's JointState and of the measurement agree.
    assert (messages['/joint_states'][10].effort[1]
            == messages['/rig/measurements'][10].torque_sensor_torque)


def test_sqlite3_on_request(tmp_path):
    bag = tmp_path / 'bag'
    result = run_kdf(['rig', '--speed-rpm', '800', '--duration', '0.2', '--storage', 'sqlite3',
                      '--bag', str(bag), '--no-progress'])
    assert result.returncode == 0, result.stderr
    (db,) = bag.glob('*.db3')
    with sqlite3.connect(db) as connection:
        assert connection.execute('select count(*) from messages').fetchone()[0] == 2000
    assert len(read_rig_bag(bag)['time']) == 1000


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_an_interrupted_recording_is_complete_up_to_the_interruption(tmp_path, sig):
    bag = tmp_path / 'bag'
    process = start_kdf(['rig', '--duration', '600', '--bag', str(bag), '--json', '--no-progress'],
                        0, tmp_path)
    wait_for_recording(bag, 2_000_000)
    code, out, err = stop(process, sig)
    assert code == 0, err
    summary = json.loads(out)
    assert summary['interrupted'] and 0 < summary['duration_s'] < 600
    messages = mcap_messages(bag)
    assert len(messages['/rig/measurements']) == summary['samples']
    assert len(read_rig_bag(bag)['time']) == summary['samples']
    assert (bag / 'metadata.yaml').exists()


def test_modes_of_the_built_in_rig(tmp_path):
    result = run_kdf(['rig', '--modes', '--json', '--campbell', str(tmp_path / 'campbell.png')])
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data['eigenfrequencies_hz'][0] == pytest.approx(55.0, rel=0.02)
    assert data['resonance_speeds_rpm']['3'] == pytest.approx(1100, rel=0.02)
    assert (tmp_path / 'campbell.png').stat().st_size > 1000


def test_orders_of_a_rig_bag_show_the_third_order_resonance(tmp_path):
    bag = tmp_path / 'bag'
    assert run_kdf(['rig', '--hold', '0.5', '--ramp', '800', '1400', '--ramp-time', '3', '--bag',
                    str(bag), '--no-progress']).returncode == 0
    result = run_kdf(['orders', str(bag), '--joint', 'carrier', '--field', 'effort', '--orders',
                      '1.5', '3', '--json', '--out', str(tmp_path / 'orders'), '--no-progress'])
    assert result.returncode == 0, result.stderr
    third = json.loads(result.stdout)['orders'][1]
    peak = third['speed_rpm'][int(np.argmax(third['amplitude']))]
    assert peak == pytest.approx(1100, rel=0.05)


def test_bad_rig_input_is_one_line(tmp_path):
    (tmp_path / 'exists').mkdir()
    (tmp_path / 'params.yaml').write_text('rig:\n  spring: 3.0\n')
    (tmp_path / 'negative.yaml').write_text('rig:\n  coupling_stiffness: -3.0\n')
    cases = ((['rig', '--bag', str(tmp_path / 'exists')], 'exists'),
             (['rig', '--storage', 'zip', '--bag', str(tmp_path / 'b')], '--storage'),
             (['rig', '--params', str(tmp_path / 'params.yaml'), '--bag', str(tmp_path / 'c')],
              'rig.spring'),
             (['rig', '--params', str(tmp_path / 'negative.yaml'), '--bag', str(tmp_path / 'd')],
              'rig.coupling_stiffness'),
             (['rig', '--eccentricity', '0.05', '--bag', str(tmp_path / 'e')], 'rig.eccentricity'),
             (['estimate', str(tmp_path / 'none')], 'does not exist'),
             (['validate-rig', str(tmp_path / 'none')], 'does not exist'))
    for args, expected in cases:
        result = run_kdf(args)
        assert result.returncode == 2 and expected in result.stderr, (args, result.stderr)
        assert 'Traceback' not in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_a_recording_killed_with_sigkill_loses_at_most_its_last_chunk(tmp_path):
    bag, recovered = tmp_path / 'bag', tmp_path / 'recovered'
    process = start_kdf(['rig', '--duration', '600', '--bag', str(bag), '--no-progress'], 0,
                        tmp_path)
    wait_for_recording(bag, 5_000_000)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=20)
    killed = next(bag.glob('*.mcap')).stat().st_size
    # The bag was never closed: readers say so in one line and point to kdf recover.
    result = run_kdf(['orders', str(bag), '--no-progress', '--out', str(tmp_path / 'o')])
    assert result.returncode == 2 and 'kdf recover' in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    result = run_kdf(['recover', str(bag), '--out', str(recovered), '--json', '--no-progress'])
    assert result.returncode == 0, result.stderr
    counts = json.loads(result.stdout)['messages']
    assert counts['/joint_states'] == counts['/rig/measurements'] > 0
    data = read_rig_bag(recovered)
    # From the first sample on, without gaps...
    assert data['time'][0] == pytest.approx(2e-4)
    assert data['time'].size == counts['/rig/measurements']
    assert np.diff(data['time']).max() == pytest.approx(2e-4, abs=1e-9)
    # ... and at most one chunk (1 MB) short of what the killed file held.
    per_message = next(recovered.glob('*.mcap')).stat().st_size / sum(counts.values())
    assert sum(counts.values()) * per_message > killed - 1.1e6
