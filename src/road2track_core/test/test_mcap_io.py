from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from road2track_core.io import (
    SchemaError,
    Writer,
    message_definition,
    read_messages,
    read_metadata,
)
from road2track_core.io.mcap_schema import SEPARATOR
from road2track_ros.domains import (
    DomainError,
    experimenter_environ,
    vehicle_domain_id,
    vehicle_environ,
)


def test_definition_embeds_every_nested_type_once():
    text = message_definition('road2track_interfaces/msg/Plan')
    assert text.startswith('# A complete track plan')
    blocks = text.split(SEPARATOR + '\n')
    headers = [b.splitlines()[0] for b in blocks[1:]]
    assert headers == ['MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time',
                       'MSG: road2track_interfaces/PlanPoint']


def test_unknown_type_is_a_clear_error():
    with pytest.raises(SchemaError, match='no definition of road2track_interfaces/msg/Nope'):
        message_definition('road2track_interfaces/Nope')
    with pytest.raises(SchemaError, match='expected a message type'):
        message_definition('Plan')


def test_round_trip_read_by_mcap_and_rosbags(tmp_path):
    path = tmp_path / 'run.mcap'
    with Writer(path, metadata={'road2track.session': {'participant_id': 'P33'}}) as w:
        for i in range(5):
            w.write('misc/rating', 'road2track_interfaces/MiscRating',
                    {'value': i, 'source': 0, 'run_time_s': 60.0 * i, 'minute_index': i,
                     'channel': 'service', 'session': {'participant_id': 'P33'}},
                    log_time_ns=(i + 1) * 10**9)
        with pytest.raises(ValueError, match='registered as'):
            w.write('misc/rating', 'road2track_interfaces/NdrtCount', {}, 0)
    got = list(read_messages(path))
    assert [(t, m.value, m.session.participant_id, ts) for t, m, ts in got] == [
        ('misc/rating', i, 'P33', (i + 1) * 10**9) for i in range(5)]
    assert read_metadata(path)['road2track.session'] == {'participant_id': 'P33'}
    with AnyReader([Path(path)]) as reader:
        values = [reader.deserialize(raw, c.msgtype).value for c, _, raw in reader.messages()]
    assert values == [0, 1, 2, 3, 4]


def test_missing_file():
    with pytest.raises(FileNotFoundError, match='no such MCAP file'):
        list(read_messages('/nonexistent/run.mcap'))


def test_domain_environments():
    env = vehicle_environ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': 'x'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert 'ROS_STATIC_PEERS' not in env
    lap = experimenter_environ(73, {'ROS_DOMAIN_ID': '5'})
    assert lap['ROS_DOMAIN_ID'] == '73' and lap['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert vehicle_domain_id({}) == 0 and vehicle_domain_id({'ROS_DOMAIN_ID': '12'}) == 12
    with pytest.raises(DomainError):
        vehicle_domain_id({'ROS_DOMAIN_ID': 'abc'})
    with pytest.raises(DomainError):
        experimenter_environ(300)
