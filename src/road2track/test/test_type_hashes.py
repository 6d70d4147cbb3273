"""Recorded bags carry each topic's type hash as rosbag2 (Jazzy) records it.

rosbag2's recorder takes the publishers' hash (``TopicEndpointInfo.topic_type_hash``, the
``RIHS01_`` hash of REP 2011 over the type description) into ``type_description_hash`` of
metadata.yaml and ``topic_type_hash`` of the MCAP channel metadata. Here the recorder node
records live publishers; the hashes are read back with rosbags (its rosbag2 reader) and the
mcap library, and checked against what rclpy reports for the publishers and against rosbags'
own RIHS01 computation from the definitions embedded in the bag.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from road2track_core import io as mcap_io
from road2track_core.io import bag


@pytest.mark.parametrize('hashes, want', [
    (['RIHS01_' + 'a' * 64, 'RIHS01_' + 'a' * 64], ('RIHS01_' + 'a' * 64, False)),
    (['INVALID', 'RIHS01_' + 'b' * 64, ''], ('RIHS01_' + 'b' * 64, False)),  # one without
    (['RIHS01_' + 'a' * 64, 'RIHS01_' + 'b' * 64], ('', True)),                # conflict
    ([], ('', False)), (['INVALID'], ('', False)),
])
def test_common_type_hash_is_rosbag2s_rule(hashes, want):
    assert bag.common_type_hash(hashes) == want


def test_installed_type_hash_is_rosbags_rihs01_of_the_definition():
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for t in ('std_msgs/msg/String', 'nav_msgs/msg/Odometry', 'sensor_msgs/msg/Imu',
              'diagnostic_msgs/msg/DiagnosticArray'):
        got = mcap_io.installed_type_hash(t)
        assert got.startswith('RIHS01_') and len(got) == 7 + 64
        assert got == store.hash_rihs01(t), t
    assert mcap_io.installed_type_hash('std_msgs/msg/NoSuchType') == ''


@pytest.mark.ros
def test_recorded_bag_has_the_publishers_type_hashes(tmp_path):
    from nav_msgs.msg import Odometry
    import rclpy
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader
    from std_msgs.msg import String

    from road2track_interfaces.msg import VehicleState
    from road2track_ros import qos

    run = tmp_path / 'run'
    rec = subprocess.Popen(
        [str(Path(sys.executable).parent / 'recorder_node'), '--ros-args', '-p',
         f'output.path:={run}', '-p', "topics:=['/th/chatter', '/th/odom', '/th/state']",
         '-p', 'discovery.interval_s:=0.2', '-p', 'parameters.collect:=false'],
        env=os.environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    topics = {'/th/chatter': String, '/th/odom': Odometry, '/th/state': VehicleState}
    rclpy.init()
    node = rclpy.create_node('type_hash_test')
    try:
        pubs = [node.create_publisher(t, name, qos.STREAM) for name, t in topics.items()]
        pubs.append(node.create_publisher(String, '/th/chatter', qos.STREAM))  # two publishers
        live = {}
        end = time.monotonic() + 20
        while time.monotonic() < end and len(live) < len(topics):
            for p in pubs:
                p.publish(p.msg_type())
            rclpy.spin_once(node, timeout_sec=0.1)
            for name in topics:
                subs = node.get_subscriptions_info_by_topic(name)
                if subs:  # the recorder subscribed: what rclpy reports for the publishers
                    live[name] = {str(i.topic_type_hash)
                                  for i in node.get_publishers_info_by_topic(name)}
        for _ in range(10):
            for p in pubs:
                p.publish(p.msg_type())
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=30)
    assert rec.returncode == 0, out[-3000:]
    assert set(live) == set(topics), out[-3000:]
    with Reader(run) as reader:                     # metadata.yaml, as rosbags reads it
        digest = {c.topic: c.digest for c in reader.connections}
    with AnyReader([run]) as reader:                # RIHS01 of the embedded definitions
        embedded = {c.topic: reader.typestore.hash_rihs01(c.msgtype) for c in reader.connections}
    from mcap.reader import make_reader

    with open(bag.mcap_files(run)[0], 'rb') as f:
        channels = {c.topic: c.metadata for c in make_reader(f).get_summary().channels.values()}
    for name in topics:
        (h,) = live[name]
        assert h.startswith('RIHS01_'), live
        assert digest[name] == h == embedded[name], name
        assert channels[name]['topic_type_hash'] == h
    # a bag rebuilt from its files (ros2 bag reindex, crash recovery) keeps them
    rebuilt = bag.metadata_from_files(run)['rosbag2_bagfile_information']
    assert {t['topic_metadata']['name']: t['topic_metadata']['type_description_hash']
            for t in rebuilt['topics_with_message_count']} == digest
