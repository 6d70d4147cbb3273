"""The bridge and simulated time: refused on a real SocketCAN bus, accepted on vcan."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

from can_bridge_node.errors import ConfigError
from can_bridge_node.simtime import check_sim_time_bus, is_virtual_interface
from road2track_core.can.transport import BusSettings


def fake_sysfs(tmp_path):
    """A /sys/class/net with a real CAN device (can0) and a virtual one (vcan0)."""
    net = tmp_path / 'class' / 'net'
    net.mkdir(parents=True)
    real = tmp_path / 'devices' / 'pci0000:00' / '0000:00:1c.0' / 'net' / 'can0'
    virt = tmp_path / 'devices' / 'virtual' / 'net' / 'vcan0'
    for d in (real, virt):
        d.mkdir(parents=True)
    (net / 'can0').symlink_to(real)
    (net / 'vcan0').symlink_to(virt)
    return str(net)


def test_sim_time_refused_on_a_real_socketcan_interface(tmp_path):
    net = fake_sysfs(tmp_path)
    assert not is_virtual_interface('can0', net) and is_virtual_interface('vcan0', net)
    assert not is_virtual_interface('can7', net)  # absent: not known to be virtual
    with pytest.raises(ConfigError, match='clock.allow_sim_time_on_socketcan'):
        check_sim_time_bus(BusSettings(interface='socketcan', channel='can0'), False, net)
    with pytest.raises(ConfigError, match='can7'):
        check_sim_time_bus(BusSettings(interface='socketcan', channel='can7'), False, net)
    # told otherwise, a virtual interface, or no SocketCAN at all: accepted
    check_sim_time_bus(BusSettings(interface='socketcan', channel='can0'), True, net)
    check_sim_time_bus(BusSettings(interface='socketcan', channel='vcan0'), False, net)
    check_sim_time_bus(BusSettings(interface='remote'), False, net)
    check_sim_time_bus(BusSettings(interface='virtual', channel='can0'), False, net)


def _exe():
    path = shutil.which('can_bridge_node', path=str(Path(sys.executable).parent))
    if path is None:
        pytest.skip('can_bridge_node not installed (run scripts/setup.sh)')
    return path


def test_bridge_node_exits_2_with_use_sim_time_on_socketcan():
    if is_virtual_interface('can0'):
        pytest.skip('this machine has a virtual can0')
    p = subprocess.run([_exe(), '--ros-args', '-p', 'use_sim_time:=true',
                        '-p', 'bus.interface:=socketcan', '-p', 'bus.channel:=can0',
                        '-p', 'plan.allow_unverified:=true'],
                       env=os.environ, capture_output=True, text=True, timeout=60)
    out = p.stdout + p.stderr
    assert p.returncode == 2, out
    assert 'use_sim_time' in out and 'clock.allow_sim_time_on_socketcan' in out, out
    # without use_sim_time the same bus is not refused for the clock (it fails on the
    # missing interface, or waits for it, instead)
    assert 'refused on the SocketCAN' in out


def test_sim_time_driver_supervises_on_simulated_time_from_its_first_step():
    """No 'bus silent' for the frames sent before the bridge listened; silence after that
    is measured on the steps' simulated time, not the wall clock."""
    from can_bridge_node.bridge import BridgeCore, BridgeSettings
    from can_bridge_node.simtime import SimTimeDriver

    events, done = [], []
    core = BridgeCore(BridgeSettings(bus=BusSettings(interface='virtual', channel='simtime-t'),
                                     allow_unverified_plan=True),
                      on_event=lambda level, text: events.append(text))
    drv = SimTimeDriver(core, done.append, frame_wait_s=0.01)
    drv.attach()
    try:
        t0 = 1_000_000 * 10**9
        drv.on_progress('vehicle_sim_node', 7, t0)   # 7 frames sent before it listened
        drv.on_progress('vehicle_sim_node', 7, t0 + 100_000_000)
        assert not [e for e in events if 'silent' in e], events
        assert done == [t0, t0 + 100_000_000] and drv.now_s == pytest.approx(t0 * 1e-9 + 0.1)
        drv.on_progress('vehicle_sim_node', 7, t0 + 400_000_000)   # 0.3 s of silence
        assert [e for e in events if 'silent' in e], events
    finally:
        core.close()
