"""Every command that reads a bag (`kdf orders`, `kdf replay`, `kdf estimate`, `kdf
validate-rig`) answers a broken one with one error line naming the bag and exit 2, never a
traceback: truncated, empty, without metadata, with a type this installation does not know,
with a topic that holds no messages."""
import shutil

import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from harness import run_kdf, write_bag

COMMANDS = {
    'orders': ['orders', '{bag}', '--no-progress', '--out', '{tmp}/o'],
    'replay': ['replay', '{bag}', '--rate', '0', '--no-progress'],
    'estimate': ['estimate', '{bag}', '--no-progress', '--out', '{tmp}/f.yaml'],
    'validate-rig': ['validate-rig', '{bag}', '--no-progress', '--out', '{tmp}/v'],
}


def unknown_type_bag(path):
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg('float64 value', 'nowhere_msgs/msg/Thing'))
    Thing = store.types['nowhere_msgs/msg/Thing']
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/joint_states', 'nowhere_msgs/msg/Thing',
                                           typestore=store)
        for i in range(10):
            writer.write(connection, i + 1,
                         store.serialize_cdr(Thing(value=float(i)), 'nowhere_msgs/msg/Thing'))
    return path


def silent_topic_bag(path):
    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState', typestore=store)
    return path


@pytest.fixture(scope='module')
def broken(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('broken')
    good = write_bag(tmp / 'good', StoragePlugin.MCAP, seconds=0.5)
    bags = {}
    bags['no_metadata'] = tmp / 'no_metadata'
    shutil.copytree(good, bags['no_metadata'])
    (bags['no_metadata'] / 'metadata.yaml').unlink()
    bags['empty'] = tmp / 'empty'
    bags['empty'].mkdir()
    bags['truncated'] = tmp / 'truncated'
    shutil.copytree(good, bags['truncated'])
    data = next(bags['truncated'].glob('*.mcap'))
    data.write_bytes(data.read_bytes()[:20000])
    bags['unknown_type'] = unknown_type_bag(tmp / 'unknown_type')
    bags['silent_topic'] = silent_topic_bag(tmp / 'silent_topic')
    bags['missing'] = tmp / 'missing'
    return bags


@pytest.mark.parametrize('kind', ['no_metadata', 'empty', 'truncated', 'unknown_type',
                                  'silent_topic', 'missing'])
@pytest.mark.parametrize('command', sorted(COMMANDS))
def test_a_broken_bag_is_one_line_and_exit_2(broken, tmp_path, command, kind):
    args = [a.format(bag=broken[kind], tmp=tmp_path) for a in COMMANDS[command]]
    result = run_kdf(args, timeout=120)
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in result.stderr, result.stderr
    assert 'error' in lines[0], lines[0]
    assert 'BAG' in lines[0] or '--topic' in lines[0] or '--joint' in lines[0], lines[0]
