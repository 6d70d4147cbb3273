"""The vehicle graph's environment: the loopback-only Fast DDS profile, nothing adding peers."""

import os
from pathlib import Path
import xml.etree.ElementTree as ET

import pytest

from road2track_ros import domains

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def test_profile_ships_as_package_data_and_restricts_udp_to_loopback():
    path = Path(domains.vehicle_profile_path())
    root = ET.parse(path).getroot()
    part = root.find('p:participant', NS)
    assert part.get('is_default_profile') == 'true'
    assert part.find('p:rtps/p:useBuiltinTransports', NS).text == 'false'
    used = {t.text for t in part.findall('p:rtps/p:userTransports/p:transport_id', NS)}
    kinds = {}
    for desc in root.findall('p:transport_descriptors/p:transport_descriptor', NS):
        kinds[desc.find('p:transport_id', NS).text] = desc
    assert used == set(kinds)
    assert sorted(kinds[t].find('p:type', NS).text for t in used) == ['SHM', 'UDPv4']
    for desc in kinds.values():
        if desc.find('p:type', NS).text == 'UDPv4':
            allowed = [i.get('name') for i in desc.findall('p:interfaces/p:allowlist/p:interface',
                                                            NS)]
            assert allowed == ['127.0.0.1']
    builtin = part.find('p:rtps/p:builtin', NS)
    for lst in ('metatrafficUnicastLocatorList', 'initialPeersList'):
        addrs = [a.text for a in builtin.findall(f'p:{lst}/p:locator/p:udpv4/p:address', NS)]
        assert addrs == ['127.0.0.1'], lst
    assert builtin.find('p:metatrafficMulticastLocatorList', NS) is None


def test_vehicle_environment_replaces_and_removes_what_would_open_the_graph():
    notes = []
    env = {'FASTRTPS_DEFAULT_PROFILES_FILE': '/home/u/mine.xml', 'ROS_STATIC_PEERS': '10.0.0.9',
           'ROS_LOCALHOST_ONLY': '1', 'ROS_DISCOVERY_SERVER': '10.0.0.9:11811',
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '7', 'HOME': '/home/u'}
    domains.apply_vehicle_discovery(env, warn=notes.append)
    profile = domains.vehicle_profile_path()
    assert env == {'FASTRTPS_DEFAULT_PROFILES_FILE': profile,
                   'FASTDDS_DEFAULT_PROFILES_FILE': profile, 'SKIP_DEFAULT_XML': '1',
                   'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT', 'ROS_DOMAIN_ID': '7',
                   'HOME': '/home/u'}
    # the user's own profile is overridden loudly, never silently
    assert any('/home/u/mine.xml ignored' in n for n in notes)
    assert any('ROS_STATIC_PEERS=10.0.0.9 ignored' in n for n in notes)
    assert any('ROS_DISCOVERY_SERVER' in n for n in notes) and len(notes) == 4
    again = []
    domains.apply_vehicle_discovery(env, warn=again.append)
    assert again == []


@pytest.mark.parametrize('rmw', ['rmw_cyclonedds_cpp', 'rmw_connextdds', 'rmw_zenoh_cpp'])
def test_other_rmw_is_refused(rmw):
    with pytest.raises(domains.VehicleGraphError, match=f'RMW_IMPLEMENTATION={rmw}'):
        domains.apply_vehicle_discovery({'RMW_IMPLEMENTATION': rmw}, warn=None)


@pytest.mark.parametrize('rmw', ['', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp'])
def test_fast_dds_rmw_is_accepted(rmw):
    env = domains.apply_vehicle_discovery({'RMW_IMPLEMENTATION': rmw}, warn=None)
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == domains.vehicle_profile_path()


def test_experimenter_environment_drops_the_vehicle_profile_only():
    vehicle = domains.vehicle_environ({'ROS_DOMAIN_ID': '3'})
    lap = domains.experimenter_environ(73, vehicle)
    assert 'FASTRTPS_DEFAULT_PROFILES_FILE' not in lap
    assert 'FASTDDS_DEFAULT_PROFILES_FILE' not in lap
    assert lap['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and lap['ROS_DOMAIN_ID'] == '73'
    own = domains.experimenter_environ(73, {'FASTRTPS_DEFAULT_PROFILES_FILE': '/lab.xml'})
    assert own['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/lab.xml'


def test_node_main_refuses_another_rmw_with_exit_2(monkeypatch, capsys):
    pytest.importorskip('rclpy')
    from road2track_ros import node_main

    monkeypatch.setenv('RMW_IMPLEMENTATION', 'rmw_cyclonedds_cpp')
    called = []
    assert node_main.run_node(lambda: called.append(1), args=[]) == node_main.EXIT_CONFIG
    assert called == []
    err = capsys.readouterr().err
    assert 'configuration error' in err and 'runs only on Fast DDS' in err
    assert os.environ['RMW_IMPLEMENTATION'] == 'rmw_cyclonedds_cpp'


def test_firewall_covers_exactly_the_vehicle_domains_ports():
    assert domains.dds_port_range(0) == (7400, 7649)
    assert domains.dds_port_range(73) == (7400 + 250 * 73, 7649 + 250 * 73)
    script = domains.vehicle_firewall_nft(5)
    assert 'iifname != "lo" udp dport 8650-8899 counter drop' in script
    assert 'hook input' in script and 'policy accept' in script
    with pytest.raises(domains.DomainError):
        domains.vehicle_firewall_nft(102)
