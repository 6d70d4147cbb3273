"""The node over DDS: service and keypad ratings are published, MISC 6 publishes an abort."""

import csv
import json
import os
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')


def _spin_until(node, cond, timeout=20.0):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return cond()


def start_logger(out, run_id='ros-test', *extra):
    cmd = [sys.executable, '-m', 'misc_logger_node.node', '--ros-args',
           '-p', 'session.participant_id:=P42', '-p', 'session.condition:=test-track',
           '-p', 'session.session_number:=2', '-p', f'session.run_id:={run_id}',
           '-p', 'session.planned_duration_s:=600.0', '-p', f'output.dir:={out}',
           '-p', 'ui.mode:=none', '-p', 'beep.mode:=none', *extra]
    return subprocess.Popen(cmd, env=os.environ, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def ros_node():
    rclpy.init()
    node = rclpy.create_node('misc_logger_test')
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def test_service_rating_is_published_and_misc6_aborts(ros_node, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_srvs.srv import Trigger

    from road2track_interfaces.msg import Abort, MiscPrompt, MiscRating, NdrtCount, SessionInfo
    from road2track_interfaces.srv import SubmitMisc
    from road2track_ros import names, qos
    from road2track_ros.diagnostics import from_msg

    node, out = ros_node, tmp_path
    keypad = node.create_publisher(MiscRating, names.MISC_KEYPAD, qos.EVENTS)
    # a keypad rating of an earlier run, kept by the transient-local publisher
    keypad.publish(MiscRating(value=9, source=MiscRating.SOURCE_KEYPAD))
    time.sleep(1.5)
    proc = start_logger(out)
    try:
        ratings, aborts, prompts, sessions = [], [], [], []
        node.create_subscription(MiscRating, names.MISC_RATING, ratings.append, qos.EVENTS)
        node.create_subscription(Abort, names.ABORT, aborts.append, qos.EVENTS)
        node.create_subscription(MiscPrompt, names.MISC_PROMPT, prompts.append, qos.EVENTS)
        node.create_subscription(SessionInfo, names.SESSION, sessions.append, qos.LATCHED)
        diags = []
        node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, lambda m: diags.extend(
            from_msg(st) for st in m.status if st.name.startswith('misc_logger')), qos.STATUS)
        client = node.create_client(SubmitMisc, names.MISC_SUBMIT)
        assert client.wait_for_service(timeout_sec=30.0), 'misc/submit never appeared'

        def call(value, source=MiscRating.SOURCE_SERVICE):
            fut = client.call_async(SubmitMisc.Request(value=value, source=source))
            assert _spin_until(node, fut.done), 'no service response'
            return fut.result()

        assert _spin_until(node, lambda: sessions and prompts)
        assert sessions[0].participant_id == 'P42' and sessions[0].run_id == 'ros-test'
        assert prompts[0].minute_index == 0 and prompts[0].session.session_number == 2

        # NDRT events from a program (video player, keypad script): misc/count_ndrt
        ndrt_msgs = []
        node.create_subscription(NdrtCount, names.NDRT_COUNT, ndrt_msgs.append, qos.EVENTS)
        counter = node.create_client(Trigger, names.MISC_COUNT_NDRT)
        assert counter.wait_for_service(timeout_sec=10.0), 'misc/count_ndrt never appeared'
        for k in (1, 2):
            fut = counter.call_async(Trigger.Request())
            assert _spin_until(node, fut.done), 'no misc/count_ndrt response'
            assert fut.result().success and fut.result().message == f'NDRT count {k}'
        assert _spin_until(node, lambda: len(ndrt_msgs) >= 2)
        assert [m.count for m in ndrt_msgs] == [1, 2]
        assert ndrt_msgs[0].session.participant_id == 'P42'

        res = call(3)
        assert res.accepted, res.message
        assert _spin_until(node, lambda: len(ratings) >= 1)
        r = ratings[0]
        assert (r.value, r.source, r.minute_index) == (3, MiscRating.SOURCE_PROMPT, 0)
        assert r.header.frame_id == 'service' and r.session.condition == 'test-track'
        assert r.channel == 'service' and r.session.state == 'running'

        bad = call(11)
        assert not bad.accepted and 'expected an integer 0-10' in bad.message
        carried = call(2, MiscRating.SOURCE_CARRIED)
        assert not carried.accepted and 'carried' in carried.message

        msg = MiscRating(value=4, source=MiscRating.SOURCE_KEYPAD)
        msg.header.stamp = node.get_clock().now().to_msg()
        keypad.publish(msg)
        assert _spin_until(node, lambda: len(ratings) >= 2)
        assert ratings[1].value == 4 and ratings[1].header.frame_id == 'keypad'

        assert call(6).accepted
        assert _spin_until(node, lambda: aborts)
        assert aborts[0].source == Abort.SOURCE_MISC and '6' in aborts[0].reason
        assert aborts[0].session.run_id == 'ros-test'
        assert [x.value for x in ratings] == [3, 4, 6]
        assert ratings[1].channel == 'keypad'
        # the latched session says how the run ended
        assert _spin_until(node, lambda: sessions[-1].state == 'terminated')
        assert sessions[-1].end_reason == 'misc_stop_level'
        # its diagnostics: one status under a stable name; the state is a value
        assert _spin_until(node, lambda: diags and diags[-1].values['state'] == 'ended')
        assert {d.name for d in diags} == {'misc_logger: session'}
        last = diags[-1]
        assert last.hardware_id == 'P42' and last.values['run_id'] == 'ros-test'
        assert (last.values['ratings'], last.values['last_misc']) == ('3', '6')
        late = call(2)
        assert not late.accepted and 'ended' in late.message
        fut = counter.call_async(Trigger.Request())
        assert _spin_until(node, fut.done)
        assert not fut.result().success and 'the run has ended' in fut.result().message
    finally:
        stop(proc)

    deadline = time.monotonic() + 10
    while not (out / 'ros-test_summary.json').exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    doc = json.loads((out / 'ros-test_summary.json').read_text())
    assert doc['summary']['misc_max'] == 6 and doc['summary']['outcome'] == 'terminated'
    assert doc['summary']['end_reason'] == 'misc_stop_level'
    assert doc['summary']['ndrt_count'] == 2
    rows = list(csv.DictReader(open(out / 'ros-test_misc.csv')))
    assert len(rows) == 11 and rows[0]['misc'] == '6' and rows[0]['source'] == 'prompt'
    assert {r['source'] for r in rows[1:]} == {'filled'}
    log = (out / 'ros-test_events.jsonl').read_text()
    assert 'expected an integer 0-10' in log and 'carried' in log
    assert 'keypad MISC 9 published' in log and 'stale' in log


@pytest.mark.parametrize('source, end_reason', [(2, 'abort'), (1, 'stop_key')])
def test_abort_from_elsewhere_ends_the_run_and_is_not_republished(ros_node, tmp_path, source,
                                                                 end_reason):
    from road2track_interfaces.msg import Abort, SessionInfo
    from road2track_ros import names, qos

    node = ros_node
    aborts, sessions = [], []
    node.create_subscription(Abort, names.ABORT, aborts.append, qos.EVENTS)
    node.create_subscription(SessionInfo, names.SESSION, sessions.append, qos.LATCHED)
    pub = node.create_publisher(Abort, names.ABORT, qos.EVENTS)
    proc = start_logger(tmp_path, 'bridge-abort', '-p', 'run.exit_on_end:=true')
    try:
        assert _spin_until(node, lambda: sessions)
        pub.publish(Abort(source=source, reason='from the test', session=sessions[0]))
        assert proc.wait(timeout=20) == 0
    finally:
        stop(proc)
    doc = json.loads((tmp_path / 'bridge-abort_summary.json').read_text())
    assert doc['summary']['end_reason'] == end_reason
    assert doc['summary']['outcome'] == 'terminated'
    _spin_until(node, lambda: len(aborts) > 1, timeout=1.0)
    assert [a.source for a in aborts] == [source]


def test_missing_participant_id_exits_2_with_a_clear_message(tmp_path):
    out = subprocess.run([sys.executable, '-m', 'misc_logger_node.node', '--ros-args',
                          '-p', 'session.condition:=on-road', '-p', f'output.dir:={tmp_path}',
                          '-p', 'ui.mode:=none'],
                         env=os.environ, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert 'session.participant_id is required' in out.stderr
    assert not list(tmp_path.iterdir())


def test_scripted_participant_node_answers_and_a_high_msdv_aborts(ros_node, tmp_path):
    from road2track_interfaces.msg import Abort, MiscRating, MsdvState, SessionInfo
    from road2track_ros import names, qos

    node = ros_node
    ratings, aborts, sessions = [], [], []
    node.create_subscription(MiscRating, names.MISC_RATING, ratings.append, qos.EVENTS)
    node.create_subscription(Abort, names.ABORT, aborts.append, qos.EVENTS)
    node.create_subscription(SessionInfo, names.SESSION, sessions.append, qos.LATCHED)
    msdv = node.create_publisher(MsdvState, names.MSDV_STATE, qos.STATUS)
    logger = start_logger(tmp_path, 'scripted', '-p', 'prompt.period_s:=4.0',
                          '-p', 'prompt.window_s:=3.0')
    participant = subprocess.Popen(
        [sys.executable, '-m', 'misc_logger_node.participant_node', '--ros-args',
         '-p', 'participant.profile:=high', '-p', 'participant.answer_delay_s:=0.5'],
        env=os.environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert _spin_until(node, lambda: sessions)
        assert _spin_until(node, lambda: ratings, timeout=30.0), 'no answer to prompt 0/1'
        assert ratings[0].value == 0 and ratings[0].header.frame_id == 'service'
        deadline = time.monotonic() + 30.0
        while not aborts and time.monotonic() < deadline:
            msdv.publish(MsdvState(msdv_total=30.0))     # 'high': MISC 7 at MSDV 30
            _spin_until(node, lambda: aborts, timeout=0.2)
        assert aborts and aborts[0].source == Abort.SOURCE_MISC
        assert ratings[-1].value == 7 and ratings[-1].source == MiscRating.SOURCE_PROMPT
    finally:
        stop(participant)
        stop(logger)
