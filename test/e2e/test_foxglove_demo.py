"""`road2track foxglove` against a live demo: what the Foxglove app would see, and its recording.

`road2track demo --duration 40 --speed 0` runs the whole vehicle graph (simulated time, as fast
as the machine allows); `road2track foxglove --vehicle --port 0` serves it. A WebSocket client
(the Foxglove protocol, as the app speaks it) subscribes to every topic the shipped layout reads
and to the live scene. The MSDV, MISC, vehicle state, plan path and the car inside the 175 m x
70 m outline must arrive; the forwarded bytes must be the recorder's (the same CDR), and every
topic of the layout must be in the demo's recording, so the layout opens both.
"""

import importlib.util
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
import pytest

from road2track import foxglove_view as fv

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BIN = Path(sys.executable).parent
PKG = Path(__file__).resolve().parents[2] / 'src' / 'road2track'
_spec = importlib.util.spec_from_file_location('foxglove_client',
                                               PKG / 'test' / 'foxglove_client.py')
fc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fc)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


def _layout_topics():
    layout = json.loads((PKG / 'foxglove' / 'road2track.json').read_text())
    text = json.dumps(layout['configById'])
    from road2track_ros import names

    topics = {t for t, _, _ in fv.forwarded_topics(names)} | {fv.SCENE_TOPIC}
    return sorted(t for t in topics if f'"{t}' in text)


def _seen_enough(client):
    from rclpy.serialization import deserialize_message

    from road2track_interfaces.msg import MsdvState, VehicleState

    msgs = client.messages
    if not all(msgs.get(t) for t in ('/msdv/state', '/vehicle/state', '/plan/path',
                                     '/misc/rating', fv.SCENE_TOPIC)):
        return False
    msdv = deserialize_message(msgs['/msdv/state'][-1], MsdvState)
    state = deserialize_message(msgs['/vehicle/state'][-1], VehicleState)
    scene = {}
    for update in msgs[fv.SCENE_TOPIC]:
        scene.update(fc.scene_entities(update))
    return (msdv.duration_s > 5 and {'x', 'y'} <= {a.axis for a in msdv.axes}
            and state.has_pose and {'area', 'plan', 'car'} <= set(scene))


def _recorded(run_dir):
    """``{topic: set of CDR payloads}`` of the demo's recording."""
    out = {}
    for path in sorted(run_dir.rglob('*.mcap')):
        with open(path, 'rb') as f:
            for _schema, channel, message in make_reader(f).iter_messages():
                out.setdefault(channel.topic, set()).add(bytes(message.data))
    return out


def test_foxglove_serves_a_live_demo_and_the_layout_opens_its_recording(tmp_path):
    out = tmp_path / 'demo'
    log = open(tmp_path / 'demo.log', 'w')  # noqa: SIM115 - closed in finally
    demo = subprocess.Popen([str(BIN / 'road2track'), 'demo', '--duration', '40', '--speed', '0',
                             '-o', str(out)], stdout=log, stderr=subprocess.STDOUT,
                            env=os.environ)
    # the demo puts its graph on a ROS domain of its own and says which: join that one
    domain, deadline = None, time.monotonic() + 120
    while domain is None and demo.poll() is None and time.monotonic() < deadline:
        found = re.search(r'ROS domain (\d+): a graph of its own',
                          (tmp_path / 'demo.log').read_text())
        domain = found.group(1) if found else time.sleep(0.2)
    assert domain is not None, (tmp_path / 'demo.log').read_text()[-3000:]
    server = subprocess.Popen([str(BIN / 'road2track'), 'foxglove', '--vehicle', '--port', '0'],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              env=dict(os.environ, ROS_DOMAIN_ID=domain))
    client = None
    try:
        port, _ = fc.wait_for_port(server)
        client = fc.Client(port)
        topics = _layout_topics()
        client.wait_channels(set(topics))
        client.subscribe(topics)
        deadline = time.monotonic() + 420
        while demo.poll() is None and time.monotonic() < deadline and not _seen_enough(client):
            client.pump(0.5)
        assert _seen_enough(client), (f'seen {sorted(client.messages)}; demo log:\n'
                                      + (tmp_path / 'demo.log').read_text()[-3000:])
        demo.wait(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        if client is not None:
            client.close()
        assert _stop(server) == 0, server.stdout.read()[-2000:]
        _stop(demo)
        log.close()
    assert demo.returncode == 0, (tmp_path / 'demo.log').read_text()[-3000:]

    scene = {}
    for update in client.messages[fv.SCENE_TOPIC]:
        scene.update(fc.scene_entities(update))
    assert scene['area']['lines'][0]['points'] == [(0, 0), (175, 0), (175, 70), (0, 70)]
    x, y, _z = scene['car']['cubes'][0]
    assert 0 <= x <= 175 and 0 <= y <= 70, (x, y)
    recorded = _recorded(out / 'run')
    assert set(topics) - {fv.SCENE_TOPIC} <= set(recorded), sorted(recorded)
    for topic in ('/msdv/state', '/misc/rating', '/plan/path'):
        served = set(client.messages[topic])
        assert served & recorded[topic], f'{topic}: no forwarded message is the recorded CDR'
