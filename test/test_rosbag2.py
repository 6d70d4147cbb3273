"""rosbag2 bags across the suite: plan QoS, path resolution, replay, report, --recover (no ROS).

The recorder core writes the bags here (src/recorder_node/test/test_recorder.py covers its
layout and crash behaviour); these tests check that the readers of the suite take a bag
directory wherever they took an MCAP file, and keep taking loose files.
"""

from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from recorder_node import recorder as rec
from road2track_core import io as mcap_io
from road2track_core.io import bag

BIN = Path(sys.executable).parent
STRING = 'std_msgs/msg/String'


def _bag(tmp_path, name='run', n=200, **kw):
    r = rec.McapRecorder(rec.RecorderSettings(output=str(tmp_path / name), **kw),
                         metadata={rec.SESSION_RECORD: rec.session_record(
                             'P07', 'test-track', 1, f'P07-{name}', 60.0)})
    r.add_topic('/chatter', STRING, mcap_io.qos_profiles_yaml([{'depth': 5}]))

    encode = mcap_io.type_encoder(STRING)
    for i in range(n):
        r.put('/chatter', encode({'data': f'tick {i}'}), 1_000_000_000 + i * 10_000_000)
    r.close()
    return tmp_path / name


def test_plan_file_carries_the_latched_qos(tmp_path):
    from road2track_core.io import load_plan, save_plan
    from road2track_core.plan import TrackPlan

    n = 20
    t = np.arange(n) * 0.1
    plan = TrackPlan(t_s=t, x_m=20 + t, y_m=np.full(n, 35.0), psi_rad=np.zeros(n),
                     v_mps=np.full(n, 1.0), ax_mps2=np.zeros(n), ay_mps2=np.zeros(n),
                     curvature_1pm=np.zeros(n), stop=np.zeros(n, bool), ts_s=0.1,
                     plan_id='qos')
    path = save_plan(plan, tmp_path / 'plan.mcap')
    with Reader(path) as reader:
        (conn,) = reader.connections
        (qos,) = conn.ext.offered_qos_profiles
    assert (qos.durability.name, qos.reliability.name, qos.history.name, qos.depth) == (
        'TRANSIENT_LOCAL', 'RELIABLE', 'KEEP_LAST', 1)
    assert load_plan(path).sha256 == plan.sha256  # the file still loads as before
    from recorder_node.player_node import qos_from_recorded
    from recorder_node.replay import iter_raw

    (m,) = list(iter_raw(path))
    from rclpy.qos import DurabilityPolicy

    assert qos_from_recorded(m.qos).durability == DurabilityPolicy.TRANSIENT_LOCAL


def test_mcap_files_resolves_bags_their_metadata_and_loose_files(tmp_path):
    d = _bag(tmp_path)
    assert bag.mcap_files(d) == [d / 'run_0.mcap']
    assert bag.mcap_files(d / 'metadata.yaml') == [d / 'run_0.mcap']
    assert bag.mcap_files(d / 'run_0.mcap') == [d / 'run_0.mcap']
    assert bag.expand([d, d / 'run_0.mcap']) == [d / 'run_0.mcap'] * 2
    with pytest.raises(bag.BagError, match='no such bag directory or MCAP file'):
        bag.mcap_files(tmp_path / 'nope')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(bag.BagError, match='without metadata.yaml and without .mcap'):
        bag.mcap_files(tmp_path / 'empty')
    (d / 'run_0.mcap').rename(d / 'moved.mcap')
    with pytest.raises(bag.BagError, match='lists missing files'):
        bag.mcap_files(d)
    (d / 'metadata.yaml').write_text('not: [a bag')
    with pytest.raises(bag.BagError, match='not a rosbag2 metadata file'):
        bag.mcap_files(d)


def test_replay_reads_a_bag_with_splits_in_order(tmp_path):
    from recorder_node.replay import iter_raw

    # the recorder checks the size between batches of up to 5000 messages: several batches
    d = _bag(tmp_path, 'split', n=12000, max_file_bytes=64 * 1024, chunk_size_bytes=4096,
             compression='none')
    assert len(bag.mcap_files(d)) >= 2
    got = [m.log_time_ns for m in iter_raw(d)]
    assert got == [1_000_000_000 + i * 10_000_000 for i in range(12000)]
    proc = subprocess.run([str(BIN / 'road2track'), 'replay', str(d), '--list'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert '/chatter' in proc.stdout and 'split_0.mcap' in proc.stdout
    bad = subprocess.run([str(BIN / 'road2track'), 'replay', str(tmp_path / 'none')],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and 'no such bag directory or MCAP file' in bad.stderr


def test_report_takes_a_bag_as_one_run(tmp_path):
    from road2track_report import runs

    # the recorder checks the size between batches of up to 5000 messages: several batches
    d = _bag(tmp_path, 'split', n=12000, max_file_bytes=64 * 1024, chunk_size_bytes=4096,
             compression='none')
    files = runs.find_mcap_files([d])
    assert files == bag.mcap_files(d) and len(files) >= 2
    assert {runs._split_stem(f) for f in files} == {'split'}
    loose = tmp_path / 'loose_000.mcap'
    loose.write_bytes(files[0].read_bytes())
    assert runs.find_mcap_files([loose]) == [loose] and runs._split_stem(loose) == 'loose'


def test_record_recover_rebuilds_a_killed_bag(tmp_path):
    d = _bag(tmp_path, n=500)
    f = d / 'run_0.mcap'
    f.write_bytes(f.read_bytes()[:int(f.stat().st_size * 0.6)])  # what a kill -9 leaves
    (d / 'metadata.yaml').unlink()                              # even without metadata
    proc = subprocess.run([str(BIN / 'road2track'), 'record', '--recover', str(d)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / 'run_recovered'
    assert f'-> {out}' in proc.stdout and 'was cut short' in proc.stdout
    with Reader(out) as reader:
        n = sum(1 for _ in reader.messages())
        assert n == reader.message_count > 0
        assert reader.connections[0].ext.offered_qos_profiles[0].depth == 5
    again = subprocess.run([str(BIN / 'road2track'), 'record', '--recover', str(d)],
                           capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and 'exists' in again.stderr
