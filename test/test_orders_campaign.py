"""`kdf orders` on a test campaign (issue 15): a folder of bags, a glob or several bags tracked
in parallel processes, each bag's files in a folder of its own, one summary (JSON and CSV)
beside them in which a bag that cannot be read is a row saying why, not a crash; and the
signal named by path giving what the JointState options give."""
import csv
import json

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin
from test_hostile_bags import kdf, leftovers, one_line

from harness import TRUTH, write_bag

FILES = {'orders.csv', 'orders.json', 'map.png', 'campbell.png', 'cuts.png', 'order_map.npz',
         'order_map.json'}


@pytest.fixture(scope='module')
def campaign(tmp_path_factory):
    """Two run-ups (MCAP, sqlite3) and a bag whose metadata is garbage, in one folder."""
    folder = tmp_path_factory.mktemp('campaign')
    write_bag(folder / 'run1', StoragePlugin.MCAP, seconds=1.5)
    write_bag(folder / 'run2', StoragePlugin.SQLITE3, seconds=1.5, wrap=2 * np.pi)
    (folder / 'broken').mkdir()
    (folder / 'broken' / 'metadata.yaml').write_bytes(b'\x00\xff' * 20)
    return folder


def test_a_folder_of_bags_is_tracked_in_parallel_with_one_summary(capsys, campaign, tmp_path):
    out = tmp_path / 'out'
    code, stdout, err = kdf(capsys, 'orders', campaign, '--workers', '2', '--out', out, '--json')
    assert code == 0, err
    assert 'kdf orders: bags' in err and 'Traceback' not in err
    printed = json.loads(stdout)
    summary = json.loads((out / 'campaign.json').read_text())
    assert printed['bags'] == summary['bags'] and summary['tracked'] == 2
    assert summary['failed'] == 1 and summary['orders'] == [1.5, 3.0]
    rows = {row['bag'].rsplit('/', 1)[-1]: row for row in summary['bags']}
    assert rows['broken']['status'] == 'failed' and 'BAG:' in rows['broken']['error']
    assert 'cannot be read as a rosbag2' in rows['broken']['error']
    assert not (out / 'broken').exists()  # nothing of a bag that was not read
    for name in ('run1', 'run2'):
        row = rows[name]
        assert row['status'] == 'ok' and row['windows'] > 30 and row['error'] is None
        assert {p.name for p in (out / name).iterdir()} == FILES
        alone = json.loads((out / name / 'orders.json').read_text())
        assert alone['samples'] == row['samples'] and alone['bag'] == row['bag']
        for cut, tracked in zip(row['orders'], alone['orders'], strict=True):
            # The bag's own estimates summed up; near the truth (a 1.5 s run-up's speed
            # curves within a window: up to 1 %).
            top = int(np.argmax(tracked['amplitude']))
            assert cut['amplitude_max'] == tracked['amplitude'][top]
            assert cut['speed_at_max_rpm'] == tracked['speed_rpm'][top]
            assert cut['amplitude_median'] == sorted(tracked['amplitude'])[row['windows'] // 2]
            assert cut['amplitude_max'] == pytest.approx(TRUTH[cut['order']][0], rel=0.015)
    with open(out / 'campaign.csv', newline='') as stream:
        table = list(csv.DictReader(stream))
    assert len(table) == 5  # a row per bag and order, one for the failed bag
    failed = [r for r in table if r['status'] == 'failed']
    assert len(failed) == 1 and failed[0]['order'] == '' and 'BAG:' in failed[0]['error']
    assert leftovers(out) == []


def test_a_glob_or_several_bags_are_a_campaign_and_a_path_gives_the_same(capsys, campaign,
                                                                          tmp_path):
    code, stdout, err = kdf(capsys, 'orders', str(campaign / 'run*'), '--no-progress', '--out',
                            tmp_path / 'joint', '--workers', '1', '--no-plots')
    assert code == 0, err
    assert '2 of 2 bags tracked; summary' in stdout
    assert {p.name for p in (tmp_path / 'joint' / 'run1').iterdir()} == {
        f for f in FILES if not f.endswith('.png')}
    code, _, err = kdf(capsys, 'orders', campaign / 'run1', campaign / 'run2', '--no-progress',
                       '--no-plots', '--out', tmp_path / 'path', '--signal',
                       '/joint_states:velocity[crankshaft]', '--angle',
                       '/joint_states:position[crankshaft]')
    assert code == 0, err
    for name in ('run1', 'run2'):
        joint = json.loads((tmp_path / 'joint' / name / 'orders.json').read_text())
        path = json.loads((tmp_path / 'path' / name / 'orders.json').read_text())
        assert path['signal'] == '/joint_states:velocity[crankshaft]'
        assert path['orders'] == joint['orders']  # the same samples, the same estimates


def test_a_campaign_without_a_good_bag_or_without_bags_is_one_line(capsys, campaign, tmp_path):
    code, _, err = kdf(capsys, 'orders', campaign / 'broken', campaign / 'nothing',
                       '--no-progress', '--out', tmp_path / 'out')
    line = one_line(err)
    assert code == 2 and 'BAG: none of the 2 bags could be tracked' in line, line
    assert (tmp_path / 'out' / 'campaign.csv').exists()
    code, _, err = kdf(capsys, 'orders', str(campaign / 'none*'), '--no-progress', '--out',
                       tmp_path / 'out')
    assert code == 2 and 'BAG: no bag matches' in one_line(err)
    code, _, err = kdf(capsys, 'orders', campaign, '--workers', '0', '--no-progress')
    assert code == 2 and '--workers: must be in [1, 64]' in one_line(err)
