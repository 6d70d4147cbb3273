"""Two processes exchange one of the suite's own messages over DDS (Fast DDS from the wheels)."""

import os
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.ros

PUB = textwrap.dedent('''
    import time, rclpy
    from road2track_interfaces.msg import MiscRating, SessionInfo
    rclpy.init()
    node = rclpy.create_node('test_pub')
    pub = node.create_publisher(MiscRating, 'misc/rating', 10)
    msg = MiscRating(value=4, source=MiscRating.SOURCE_PROMPT, run_time_s=61.5, minute_index=1,
                     session=SessionInfo(participant_id='P33', condition='test-track'))
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        pub.publish(msg)
        time.sleep(0.05)
''')

SUB = textwrap.dedent('''
    import sys, time, rclpy
    from road2track_interfaces.msg import MiscRating
    rclpy.init()
    node = rclpy.create_node('test_sub')
    got = []
    node.create_subscription(MiscRating, 'misc/rating', got.append, 10)
    deadline = time.monotonic() + 15
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    if not got:
        sys.exit(3)
    m = got[0]
    print(m.value, m.source, m.run_time_s, m.minute_index, m.session.participant_id,
          m.session.condition)
''')


def test_two_nodes_exchange_misc_rating():
    env = dict(os.environ)
    pub = subprocess.Popen([sys.executable, '-c', PUB], env=env)
    try:
        out = subprocess.run([sys.executable, '-c', SUB], env=env, capture_output=True,
                             text=True, timeout=60)
    finally:
        pub.kill()
        pub.wait()
    assert out.returncode == 0, f'no message arrived over DDS: {out.stderr}'
    assert out.stdout.split() == ['4', '0', '61.5', '1', 'P33', 'test-track']
