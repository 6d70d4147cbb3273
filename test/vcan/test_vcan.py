"""vcan tests: bridge + simulated vehicle on SocketCAN vcan0, checked with candump / canplayer.

One entry point for every machine:

* natively, where ``vcan0`` exists or can be created (``ip link add dev vcan0 type vcan``,
  needs root and the vcan module: ``modprobe vcan``);
* otherwise inside the qemu guest of ``shared/tools/vcanvm`` (path from ``ROAD2TRACK_VCANVM``,
  default ``<repo>/../shared/tools/vcanvm/run-in-vcan-vm.sh``; kernel from ``VCANVM_KROOT``,
  default ``/var/cache/road2track/vcan-kernel`` when it exists), booted once for all scenarios;
* skipped, loudly, only where neither works.

The scenarios (``vcan_scenarios.py``) use the bridge core without ROS on the wall clock, then
the ROS nodes (``clock_node``, ``can_bridge_node``, ``vehicle_sim_node``) in simulated time:
``/clock`` in lock-step with the vehicle and the bridge, so the drive is the same in the
guest (Python ~15x slower) as natively, only slower in wall time.
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import warnings

import pytest

pytestmark = pytest.mark.vcan

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SCENARIOS = HERE / 'vcan_scenarios.py'


def _run(cmd, timeout, env=None):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env=env or dict(os.environ))


def _native_vcan() -> str | None:
    """Return a reason why native vcan0 is unavailable, or None if it is usable."""
    if not shutil.which('ip'):
        return 'no ip command'
    if _run(['ip', 'link', 'show', 'vcan0'], 10).returncode == 0:
        _run(['ip', 'link', 'set', 'vcan0', 'up'], 10)
        return None
    r = _run(['ip', 'link', 'add', 'dev', 'vcan0', 'type', 'vcan'], 10)
    if r.returncode == 0:
        _run(['ip', 'link', 'set', 'vcan0', 'up'], 10)
        return None
    return f'cannot create vcan0 natively: {r.stderr.strip() or r.returncode}'


def _vm_command() -> tuple[list[str] | None, dict, str]:
    vm = os.environ.get('ROAD2TRACK_VCANVM',
                        str(REPO.parent / 'shared' / 'tools' / 'vcanvm' / 'run-in-vcan-vm.sh'))
    env = dict(os.environ)
    if not os.environ.get('VCANVM_KROOT') and Path('/var/cache/road2track/vcan-kernel').is_dir():
        env['VCANVM_KROOT'] = '/var/cache/road2track/vcan-kernel'
    if not os.access(vm, os.X_OK):
        return None, env, f'no vcanvm harness at {vm} (set ROAD2TRACK_VCANVM)'
    missing = [c for c in ('qemu-system-x86_64', 'busybox', 'candump', 'canplayer')
               if not shutil.which(c)]
    if missing:
        return None, env, (f'vcanvm needs {missing} (apt-get install qemu-system-x86 '
                           f'busybox-static kmod can-utils)')
    return [vm, '-t', '600', '-C', str(REPO), '--'], env, ''


@pytest.fixture(scope='module')
def result():
    reason = _native_vcan()
    if reason is None and shutil.which('candump') and shutil.which('canplayer'):
        cmd, env, where = [sys.executable, str(SCENARIOS)], dict(os.environ), 'native vcan0'
    else:
        prefix, env, why = _vm_command()
        if prefix is None:
            msg = (f'!!! vcan tests SKIPPED: neither native vcan0 ({reason}) nor the vcanvm '
                   f'harness ({why}) is usable; the CAN bridge is NOT tested on SocketCAN !!!')
            warnings.warn(msg, stacklevel=1)
            print(msg, file=sys.stderr)
            pytest.skip(msg)
        env['ROAD2TRACK_VCAN_SLOW'] = '3'
        cmd, where = prefix + [sys.executable, str(SCENARIOS)], 'vcanvm guest'
    r = _run(cmd, 720, env)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith('RESULT ')]
    assert lines, (f'vcan scenarios ({where}) printed no result; rc={r.returncode}\n'
                   f'stdout:\n{r.stdout[-3000:]}\nstderr:\n{r.stderr[-3000:]}')
    res = json.loads(lines[-1][len('RESULT '):])
    res['where'] = where
    assert 'error' not in res, f'vcan scenario failed ({where}): {res["error"]}'
    return res


def test_closed_loop_on_vcan0_follows_the_plan_inside_the_track(result):
    r = result
    assert r['plan_accepted'] and r['engaged'], r
    assert r['progress'] > 60, r                     # the vehicle drove along the plan
    assert 0 < r['sim_x_m'] < 175 and 0 < r['sim_y_m'] < 70
    assert r['max_cross_track_m'] < 0.8
    assert abs(r['sim_v_mps'] - 3.0) < 0.3
    assert r['decoder']['crc_errors'] == 0 and r['decoder']['dlc_errors'] == 0
    assert all(v == 0 for v in r['sim_rx_errors'].values()), r['sim_rx_errors']


def test_frames_on_the_wire_are_what_the_bridge_meant_to_send(result):
    r = result
    assert r['tx_meant'] > 100
    assert r['tx_identical'], (r['tx_meant'], r['tx_on_wire'])
    assert r['wire_points'] > 50 and r['wire_point_max_err_m'] <= 0.0026   # 0.005 m steps


def test_bridge_states_equal_offline_decode_of_captured_frames(result):
    assert result['states_matched_offline'] > 50
    assert result['states_mismatched'] == 0


def test_interface_down_mid_run_is_diagnosed_and_stop_requested_after_reconnect(result):
    r = result
    if r.get('down_skipped'):
        pytest.skip(f'vcan0 down/up not tested: {r["down_skipped"]}')
    assert r['down_diag']['can_bridge: bus'][0] == 2
    assert 'Network is down' in r['down_diag']['can_bridge: bus'][1]
    assert r['stop_reason_down'] == 'bus_lost' and r['counts']['interface_down'] >= 1
    assert r['reconnected'] and r['counts']['reconnects'] >= 1
    assert r['cmds_after_up'] >= 3
    assert r['last_cmd_stop'] == 1 and r['last_cmd_reason'] == 3    # StopReason bus_lost


def test_replay_onto_vcan0_gives_the_same_states_as_offline_decode(result):
    r = result
    assert r['replay_offline_states'] > 50
    assert r['replay_live_states'] == r['replay_offline_states']
    assert r['replay_same_values']
    assert all(v == 0 for v in r['replay_lost_or_errors'].values())


def test_ros_nodes_on_vcan0_topics_match_the_wire(result):
    """The ROS nodes on vcan0 in simulated time: can/tx is the wire, states before the plan,
    every vehicle step on vehicle/state 20 ms of /clock apart, the car follows the plan."""
    r = result
    if os.environ.get('ROAD2TRACK_VCAN_ROS') == '0':
        pytest.skip('ROS nodes on vcan0 left out (ROAD2TRACK_VCAN_ROS=0)')
    assert 'ros_tx_topic' in r, r
    print(f"vcan ROS nodes ({r['where']}): {r['ros_wall_s']} s wall (start-up "
          f"{r['ros_startup_wall_s']} s, {r['ros_drive_sim_s']} s of simulated drive in "
          f"{r['ros_drive_wall_s']} s, {r['ros_speed_achieved']}x; stop {r['ros_stop_wall_s']} "
          f"s), lock-step round {r['ros_round_timing']}, CPU while driving "
          f"{r['ros_drive_cpu_s']}")
    tail = r['ros_bridge_log_tail']
    assert all(r['ros_alive']), (r['ros_alive'], tail, r['ros_sim_log_tail'])
    assert r['ros_states_before_plan'] >= 10
    assert r['ros_state_stamps_sim'] and r['ros_state_steps_ns'] == [20_000_000], r
    assert r['ros_tx_topic'] > 20 and r['ros_tx_match'], tail
    assert r['ros_drive_sim_s'] >= 5.9, r            # the whole drive, not a wall-time cap
    x, y, v = r['ros_last_pose']
    assert 0 < x < 175 and 0 < y < 70
    assert r['ros_path_frames'] > 50 and v > 1.0, tail
    assert r['ros_max_cross_track_m'] < 0.8 and r['ros_arc_m'] > 10, r
