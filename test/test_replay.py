"""`kdf replay` into a live analysis node in its own process: at 1 kHz and 10 kHz of bag time
paced at 1x, the node's order tracks equal the offline tracking of the same bag (a dropped
message would change them), a looped bag restarts the tracking, and bad bags are one line."""
import math

import numpy as np
import pytest
from rclpy.node import Node
from rosbags.rosbag2 import StoragePlugin

from harness import executor_with, run_kdf, spin_until, start_kdf, stop, write_bag
from kdf_analysis.bags.reader import read_joint_signal
from kdf_analysis.orders.tracker import track
from kdf_msgs.msg import OrderTrack


def replay_into_analysis(ros_context, ros_domain, tmp_path, bag, replay_args, until,
                         analysis_args=()):
    analysis = start_kdf(['node', 'analysis', *analysis_args], ros_domain, tmp_path)
    probe = Node('kdf_test_tracks', context=ros_context)
    tracks = []
    probe.create_subscription(OrderTrack, 'order_tracks', tracks.append, 10000)
    try:
        with executor_with(ros_context, probe) as executor:
            assert spin_until(executor, lambda: probe.count_publishers('order_tracks') > 0, 30)
            replay = start_kdf(['replay', str(bag), '--wait-subscribers', '1', '--no-progress']
                               + replay_args,
                               ros_domain, tmp_path)
            try:
                assert spin_until(executor, lambda: until(tracks, replay), 120)
                spin_until(executor, lambda: False, 0.5)  # tracks in flight
            finally:
                code, _, err = stop(replay)
    finally:
        analysis_code, _, analysis_err = stop(analysis)
    assert analysis_code == 0, analysis_err
    return tracks, code, err, analysis_err


@pytest.mark.parametrize('rate', [1000.0, 10000.0], ids=['1kHz', '10kHz'])
def test_replayed_bag_is_tracked_live_exactly_as_offline(ros_context, ros_domain, tmp_path, rate):
    # 3 s at 1 kHz, 1 s at 10 kHz (10000 messages: within the node's queue, whatever else the
    # two cores run meanwhile; sustained, 10 kHz needs most of a core for the node).
    seconds = 3.0 if rate == 1000.0 else 1.0
    bag = write_bag(tmp_path / 'bag', StoragePlugin.MCAP, seconds=seconds, rate=rate)
    tracks, code, err, log = replay_into_analysis(
        ros_context, ros_domain, tmp_path, bag, ['--rate', '1'],
        lambda tracks, replay: replay.poll() is not None)
    assert code == 0, err
    assert f'{round(seconds * rate)} samples received' in log, log
    t, a, x = read_joint_signal(bag, '/joint_states', 'crankshaft', 'velocity')
    offline = track(t, a, x, [1.5, 3.0], 4 * math.pi, 2 * math.pi)
    assert len(offline) > 10
    assert len(tracks) == len(offline)
    different = [i for i, (live, expected) in enumerate(zip(tracks, offline, strict=True))
                 if not np.array_equal(live.amplitudes, expected.amplitudes)]
    assert not different, different
    assert [live.speed for live in tracks] == pytest.approx([e.speed for e in offline], rel=1e-9)


def test_a_rig_recording_is_tracked_live_as_offline(ros_context, ros_domain, tmp_path):
    # The torque sensor of the rig (the carrier's effort), recorded by kdf rig at 5 kHz.
    bag = tmp_path / 'rig'
    assert run_kdf(['rig', '--speed-rpm', '900', '--duration', '1.5', '--bag', str(bag),
                    '--no-progress']).returncode == 0
    tracks, code, err, log = replay_into_analysis(
        ros_context, ros_domain, tmp_path, bag, ['--rate', '1', '--topics', '/joint_states'],
        lambda tracks, replay: replay.poll() is not None,
        ['--ros-args', '-p', 'joint:=carrier', '-p', 'field:=effort'])
    assert code == 0, err
    assert '7500 samples received' in log, log
    t, a, x = read_joint_signal(bag, '/joint_states', 'carrier', 'effort')
    offline = track(t, a, x, [1.5, 3.0], 4 * math.pi, 2 * math.pi)
    assert len(tracks) == len(offline) > 10
    for live, expected in zip(tracks, offline, strict=True):
        assert list(live.amplitudes) == pytest.approx(expected.amplitudes, rel=1e-9)
    assert tracks[0].signal == 'joint_states/carrier/effort' and tracks[0].unit == 'N m'


def test_a_looped_bag_restarts_the_tracking(ros_context, ros_domain, tmp_path):
    bag = write_bag(tmp_path / 'bag', StoragePlugin.SQLITE3, wrap=2 * math.pi, seconds=1.5,
                    rate=1000.0)
    t, a, x = read_joint_signal(bag, '/joint_states', 'crankshaft', 'velocity')
    per_pass = len(track(t, a, x, [1.5, 3.0], 4 * math.pi, 2 * math.pi))
    tracks, _, _, _ = replay_into_analysis(
        ros_context, ros_domain, tmp_path, bag, ['--rate', '3', '--loop'],
        lambda tracks, replay: len(tracks) >= 3.5 * per_pass)
    stamps = [tr.header.stamp.sec + tr.header.stamp.nanosec * 1e-9 for tr in tracks]
    # Time jumps back at each loop and every whole pass is tracked alike (the wrapped position
    # unwrapped); the first pass is left out, its start may race the discovery.
    jumps = [i + 1 for i in range(len(stamps) - 1) if stamps[i + 1] < stamps[i]]
    assert len(jumps) >= 3
    second, third = tracks[jumps[0]:jumps[1]], tracks[jumps[1]:jumps[2]]
    assert len(second) == len(third) == per_pass
    assert all(np.array_equal(p.amplitudes, q.amplitudes)
               for p, q in zip(second, third, strict=True))


def test_bad_bags_and_arguments_are_one_line(tmp_path):
    bag = write_bag(tmp_path / 'bag', StoragePlugin.MCAP, seconds=0.2)
    for args, expected in ((['replay', str(tmp_path / 'none')], 'does not exist'),
                           (['replay', str(bag), '--topics', '/nothing'], '/nothing not in'),
                           (['replay', str(bag), '--rate', '-1'], '--rate')):
        result = run_kdf(args)
        assert result.returncode == 2 and expected in result.stderr, result.stderr
        assert 'Traceback' not in result.stderr and len(result.stderr.strip().splitlines()) == 1
