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


def _bind_udp(port):
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', port))
    return s


def test_a_domain_with_a_bound_port_is_busy_and_not_chosen(own_domain):
    lo, hi = domains.dds_port_range(own_domain)
    assert domains.domain_ports_in_use(own_domain) == []
    domains.check_domain_empty(own_domain)
    with _bind_udp(lo + 10 + 2 * 3):   # participant 3's discovery port, as Fast DDS binds it
        assert domains.domain_ports_in_use(own_domain) == [lo + 16]
        assert domains.participant_ids(own_domain) == [3]
        with pytest.raises(domains.DomainBusyError, match=f'ROS domain {own_domain} is not '
                                                          f'empty.*{lo + 16}'):
            domains.check_domain_empty(own_domain)
    # not reserved by this test's fixture lock alone: a lock is a second, separate reason


def test_reserve_skips_used_and_reserved_domains_and_releases(own_domain):
    pool = [d for d in domains.OWN_DOMAIN_CANDIDATES if d != own_domain]
    free = [d for d in pool if not domains.domain_ports_in_use(d)][:3]
    assert len(free) == 3
    a = domains.reserve_free_domain(candidates=free, start=0)
    b = domains.reserve_free_domain(candidates=free, start=0)
    try:
        assert a.domain_id != b.domain_id and {a.domain_id, b.domain_id} <= set(free)
        lo, _ = domains.dds_port_range(free[2])
        with _bind_udp(lo + 10):   # the last free one now has a participant
            with pytest.raises(domains.DomainBusyError, match='no free ROS domain'):
                domains.reserve_free_domain(candidates=free, start=0)
    finally:
        a.release()
        b.release()
        b.release()   # idempotent
    with domains.reserve_free_domain(candidates=free, start=0) as again:
        assert again.domain_id == free[0]   # released: free again


def test_reserve_never_takes_the_excluded_or_the_experimenter_domain():
    assert 0 not in domains.OWN_DOMAIN_CANDIDATES
    assert domains.EXPERIMENTER_DOMAIN_ID not in domains.OWN_DOMAIN_CANDIDATES
    with pytest.raises(domains.DomainBusyError, match='no domain id'):
        domains.reserve_free_domain(exclude={5}, candidates=[5])


def test_the_test_session_runs_on_a_reserved_free_domain():
    import fcntl

    d = int(os.environ['ROS_DOMAIN_ID'])
    lock = Path(domains.tempfile.gettempdir()) / 'road2track-domains' / f'domain-{d}.lock'
    fd = os.open(lock, os.O_RDWR)
    try:   # the root conftest holds it: nobody else can take this domain
        with pytest.raises(OSError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)


@pytest.mark.ros
def test_a_node_refuses_to_start_beside_a_node_of_its_name(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    exe = str(Path(sys.executable).parent / 'msdv_monitor_node')
    first = subprocess.Popen([exe], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             env=os.environ)
    try:
        end = time.monotonic() + 60
        while not domains.domain_ports_in_use(int(os.environ['ROS_DOMAIN_ID'])):
            assert time.monotonic() < end and first.poll() is None
            time.sleep(0.2)
        time.sleep(1.0)
        second = subprocess.run([exe], capture_output=True, text=True, env=os.environ,
                                timeout=60)
        assert second.returncode == 2, second.stderr
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and 'a node named /msdv_monitor already runs on ROS domain' in \
            lines[0], second.stderr
        log = tmp_path / 'other.log'
        with open(log, 'w') as f:   # another name is welcome
            other = subprocess.Popen([exe, '--ros-args', '-r', '__node:=msdv_monitor_2'],
                                     stdout=f, stderr=subprocess.STDOUT, env=os.environ)
        end = time.monotonic() + 60
        while 'MSDV of' not in log.read_text():
            assert time.monotonic() < end and other.poll() is None, log.read_text()
            time.sleep(0.2)
        other.send_signal(signal.SIGINT)
        assert other.wait(timeout=30) == 0, log.read_text()
    finally:
        first.send_signal(signal.SIGINT)
        first.wait(timeout=30)


def test_bag_metadata_with_a_key_twice_is_refused_with_the_line(tmp_path):
    from road2track_core.io import bag

    (tmp_path / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  version: 9\n  relative_file_paths: [a_0.mcap]\n'
        '  relative_file_paths: [b_0.mcap]\n')
    with pytest.raises(bag.BagError, match=r"metadata.yaml:4: duplicate key "
                                           r"'relative_file_paths' \(first at line 3\)"):
        bag.read_metadata(tmp_path)


_LATE_NODE = '''
import sys, time, rclpy
rclpy.init()
nodes = [rclpy.create_node(f'crowd_{i}') for i in range(int(sys.argv[1]))]
print('participant', flush=True)
time.sleep(float(sys.argv[2]))
if sys.argv[3]:
    nodes.append(rclpy.create_node(sys.argv[3]))
    print('node', flush=True)
time.sleep(120)
'''


@pytest.mark.ros
def test_the_guard_hears_every_participant_not_just_as_many_nodes():
    """A process of many nodes cannot stand in for a participant whose node list is late.

    Before, the guard counted node names against participants: a crowd of 6 nodes in one
    process made it think it had heard everyone, and a node of its own name that another
    process created 3 s after its participant started ran beside it.
    """
    import subprocess
    import sys
    import time

    d = int(os.environ['ROS_DOMAIN_ID'])
    crowd = subprocess.Popen([sys.executable, '-c', _LATE_NODE, '6', '0', ''],
                             stdout=subprocess.PIPE, text=True, env=os.environ)
    late = subprocess.Popen([sys.executable, '-c', _LATE_NODE, '0', '4', 'msdv_monitor'],
                            stdout=subprocess.PIPE, text=True, env=os.environ)
    try:
        assert crowd.stdout.readline().strip() == 'participant'
        assert late.stdout.readline().strip() == 'participant'
        end = time.monotonic() + 30
        while len(domains.participant_ids(d)) < 2:
            assert time.monotonic() < end
            time.sleep(0.1)
        exe = str(Path(sys.executable).parent / 'msdv_monitor_node')
        try:
            second = subprocess.run([exe], capture_output=True, text=True, env=os.environ,
                                    timeout=40)
        except subprocess.TimeoutExpired as e:
            pytest.fail(f'a second /msdv_monitor started beside the late one: {e.stderr}')
        assert second.returncode == 2, second.stderr
        assert 'a node named /msdv_monitor already runs on ROS domain' in second.stderr, \
            second.stderr
        assert late.poll() is None
    finally:
        for p in (crowd, late):
            p.kill()
            p.wait(timeout=30)
