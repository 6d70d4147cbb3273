"""No run listens to another: two demos at once, and a demo beside a running session.

Before, two demos on one PC shared the ROS domain, the topics and the services: demo A exited 0
with a table claiming test-track MSDV_x +128 % from a bag holding two plans, three sessions and
two cars' interleaved states, and demo B died with "planner/start failed: already running".
A demo started on the vehicle PC joined the real graph.

Now each demo takes a domain of its own (``road2track.demo.own_domain``: no participant on it,
reserved against other runs, never the shell's ``ROS_DOMAIN_ID``), and a session's nodes refuse
to start beside a node of their own name or, for the MISC logger, beside another session
(``road2track_ros.node_main.graph_guard``). The drives are short (40 s, ``--speed 0``) and use
different seeds, so a bag that got the other demo's plan or states would show it.
"""

from collections import Counter
import json
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import pytest

from road2track_core import io as mcap_io
from road2track_core.io import bag

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BIN = Path(sys.executable).parent
DEMO = ['demo', '--duration', '40', '--speed', '0']


def _demo(out: Path, seed: int, env: dict) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / 'road2track'), *DEMO, '--seed', str(seed), '-o',
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env, stdin=subprocess.DEVNULL)


def _finish(proc: subprocess.Popen, timeout: float = 1200) -> str:
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def _domain_of(output: str) -> int:
    m = re.search(r'ROS domain (\d+): a graph of its own', output)
    assert m, output[-3000:]
    return int(m.group(1))


def _contents(run: Path) -> dict:
    """What a bag holds: message counts, plans, session run ids, state stamps and jumps."""
    counts: Counter = Counter()
    plans, sessions, participants = set(), set(), set()
    stamps, xy = [], []
    for f in bag.mcap_files(run):
        for topic, msg, _ in mcap_io.read_messages(f):
            name = topic.lstrip('/')
            counts[name] += 1
            if name == 'vehicle/state':
                stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
                xy.append((msg.x_m, msg.y_m))
            elif name == 'plan':
                plans.add(msg.sha256)
            elif name == 'session':
                sessions.add(msg.run_id)
                participants.add(msg.participant_id)
    jumps = sum(1 for a, b in zip(xy, xy[1:], strict=False)
                if math.isfinite(a[0] + b[0]) and math.hypot(b[0] - a[0], b[1] - a[1]) > 1.0)
    return {'counts': counts, 'plans': plans, 'sessions': sessions,
            'participants': participants - {''}, 'duplicate_stamps': len(stamps) - len(
                set(stamps)), 'backwards': sum(b < a for a, b in zip(stamps, stamps[1:],
                                                                     strict=False)),
            'jumps': jumps}


def _check_demo(out: Path, output: str, code: int) -> dict:
    """The demo ended well and its bag holds one plan, one session, one car."""
    assert code == 0, output[-4000:]
    assert 'reached the end of the plan' in output, output[-3000:]
    got = _contents(out / 'run')
    assert len(got['plans']) == 1 and got['counts']['plan'] == 1, got
    assert got['sessions'] == {'P00-s1-test-track-demo'}, got
    assert got['duplicate_stamps'] == 0 and got['backwards'] == 0 and got['jumps'] == 0, got
    assert got['counts']['vehicle/state'] > 40 * 50, got   # the whole drive at 50 Hz
    table = {r['axis']: r for r in json.loads((out / 'demo_summary.json').read_text())[
        'msdv_table']}
    for axis in ('x', 'y', 'total'):   # sane: the driven dose near the plan's
        gen, track = table[axis]['generated'], table[axis]['test-track']
        assert gen > 0 and 0.5 * gen < track < 2.5 * gen, (axis, gen, track)
    return got


def test_two_demos_at_once_each_get_a_graph_of_their_own(tmp_path):
    env = dict(os.environ)
    a = _demo(tmp_path / 'a', 1, env)
    time.sleep(2.0)   # both plan and start their graphs at about the same time
    b = _demo(tmp_path / 'b', 3, env)
    out_a, out_b = _finish(a), _finish(b)
    da, db = _domain_of(out_a), _domain_of(out_b)
    assert da != db and int(os.environ['ROS_DOMAIN_ID']) not in (da, db)
    got_a = _check_demo(tmp_path / 'a', out_a, a.returncode)
    got_b = _check_demo(tmp_path / 'b', out_b, b.returncode)
    assert got_a['plans'] != got_b['plans']   # different seeds: neither got the other's


def _session(tmp: Path, participant: str, env: dict) -> list[subprocess.Popen]:
    """Start a session's recorder and MISC logger on ``env``'s domain."""
    common = ['-p', f'session.participant_id:={participant}', '-p',
              'session.condition:=test-track', '-p', f'session.run_id:={participant}-iso']
    rec = subprocess.Popen([str(BIN / 'recorder_node'), '--ros-args', '-p',
                            f'output.path:={tmp / f"{participant}_run"}', *common],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    misc = subprocess.Popen([str(BIN / 'misc_logger_node'), '--ros-args', *common, '-p',
                             f'output.dir:={tmp / f"{participant}_misc"}', '-p', 'ui.mode:=none',
                             '-p', 'beep.mode:=none'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    return [rec, misc]


def _wait_for_session(domain: int, timeout: float = 60.0) -> None:
    import rclpy

    from road2track_ros.domains import domain_ports_in_use

    rclpy.init()
    try:
        node = rclpy.create_node('isolation_probe')
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if node.count_publishers('/session') and domain_ports_in_use(domain):
                return
            time.sleep(0.2)
        pytest.fail('the session never published session')
    finally:
        rclpy.try_shutdown()


def _stop(procs: list[subprocess.Popen]) -> list[str]:
    outs = []
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        outs.append(_finish(p, timeout=30))
    return outs


def test_a_demo_beside_a_running_session_goes_to_another_domain(tmp_path):
    env = dict(os.environ)   # the session's domain is this shell's ROS_DOMAIN_ID
    domain = int(env['ROS_DOMAIN_ID'])
    session = _session(tmp_path, 'P07', env)
    try:
        _wait_for_session(domain)
        demo = _demo(tmp_path / 'demo', 1, env)
        out = _finish(demo)
        assert _domain_of(out) != domain
        _check_demo(tmp_path / 'demo', out, demo.returncode)
        # a second session on the same domain is refused, before it starts anything
        second = _session(tmp_path, 'P08', env)
        outs = [_finish(p, timeout=120) for p in second]
        assert second[1].returncode == 2, outs[1]
        assert ('another session already publishes /session' in outs[1]
                or 'a node named /misc_logger already runs' in outs[1]), outs[1]
        assert second[0].returncode == 2, outs[0]   # its recorder records nothing of P07
        assert 'a node named /recorder already runs' in outs[0], outs[0]
        assert not (tmp_path / 'P08_run').exists()
        assert not (tmp_path / 'P08_misc').exists() or not any(
            (tmp_path / 'P08_misc').rglob('*.csv'))
        assert all(p.poll() is None for p in session), 'the running session was disturbed'
    finally:
        outs = _stop(session)
    got = _contents(tmp_path / 'P07_run')
    # the session graph got nothing of the demo: no plan, no car, no ratings, no other session
    assert got['counts']['plan'] == 0 and got['counts']['vehicle/state'] == 0, got
    assert got['counts']['msdv/state'] == 0 and got['counts']['misc/rating'] == 0, got
    assert got['sessions'] == {'P07-iso'} and got['participants'] == {'P07'}, (got, outs)
