"""Helper processes of the network-namespace tests (run as ``python agent.py MODE ...``).

``probe``   on the vehicle PC, a vehicle-graph participant (road2track_ros.node_main's
            init_vehicle_graph, the loopback-only profile): records what the vehicle graph
            carries; on stdin ``status`` prints it as one JSON line, ``positive`` exercises the
            suite's nodes (feeds vehicle states, calls the four services) and prints the result.
``rogue``   on another host: publishes ``plan``, ``abort``, ``vehicle/state``, ``misc/input``
            (all marked ``rogue``) and calls ``can_bridge/rearm``, ``planner/start``,
            ``msdv/reset``, ``misc/submit`` on every domain of ``--domains`` for ``--seconds``;
            its discovery setting comes from the environment; prints one JSON line.
``listen``  a plain UDP socket per port of ``--ports`` on the vehicle PC's network address
            (the vehicle graph's own sockets are on 127.0.0.1, so these ports are free there):
            counts the datagrams arriving from each source address for ``--seconds``.
``control`` the positive control on the vehicle PC, *without* the profile (subnet discovery):
            counts the rogue's messages and service calls on every domain of ``--domains``
            for ``--seconds``; one JSON line.
"""

import argparse
import json
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

from road2track_interfaces.msg import Abort, MiscRating, MsdvState, Plan, PlanPoint, VehicleState
from road2track_interfaces.srv import SubmitMisc
from road2track_ros import names, qos
from road2track_ros.stamps import to_stamp

MARK = 'rogue'
TOPICS = ((names.PLAN, Plan, qos.LATCHED), (names.ABORT, Abort, qos.EVENTS),
          (names.VEHICLE_STATE, VehicleState, qos.STREAM), ('misc/input', MiscRating, qos.EVENTS))
TRIGGERS = (names.BRIDGE_REARM, names.PLANNER_START, names.MSDV_RESET)
ROGUE_MISC = 9   # >= the logger's stop level: accepted, it would abort the run


def _is_rogue(topic: str, msg) -> bool:
    if topic == names.PLAN:
        return msg.plan_id == MARK
    if topic == names.ABORT:
        return msg.reason == MARK
    if topic == names.VEHICLE_STATE:
        return msg.header.frame_id == MARK
    return msg.value == ROGUE_MISC


def _spin_in_thread(node: Node, context: Context | None = None):
    """Spin ``node`` in a thread; returns the stopper to call before destroying the node."""
    ex = SingleThreadedExecutor(context=context or node.context)
    ex.add_node(node)
    thread = threading.Thread(target=_spin, args=(ex,), daemon=True)
    thread.start()

    def stop():
        ex.shutdown(timeout_sec=2.0)
        thread.join(timeout=5.0)
    return stop


def _spin(ex):
    try:
        ex.spin()
    except Exception:  # noqa: BLE001 - shutdown at the end of the process
        pass


def _wait(future, timeout: float):
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.02)
    return future.result() if future.done() else None


def _emit(obj) -> None:
    sys.stdout.write(json.dumps(obj) + '\n')
    sys.stdout.flush()


# -- probe -------------------------------------------------------------------------------------
class Probe(Node):
    def __init__(self) -> None:
        super().__init__('netns_probe')
        self.lock = threading.Lock()
        self.seen = {t: [] for t, _, _ in TOPICS}
        self.ratings: list[tuple[int, int]] = []
        self.msdv: MsdvState | None = None
        self.max_samples = 0
        self.diag: dict[str, dict] = {}
        for topic, ty, profile in TOPICS:
            self.create_subscription(ty, topic, self._recorder(topic), profile)
        self.create_subscription(MiscRating, names.MISC_RATING,
                                 lambda m: self.ratings.append((int(m.value), int(m.source))),
                                 qos.EVENTS)
        self.create_subscription(MsdvState, names.MSDV_STATE, self._on_msdv, qos.STATUS)
        self.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos.STATUS)
        self.triggers = {n: self.create_client(Trigger, n) for n in TRIGGERS}
        self.submit = self.create_client(SubmitMisc, names.MISC_SUBMIT)
        self.state_pub = self.create_publisher(VehicleState, names.VEHICLE_STATE, qos.STREAM)

    def _recorder(self, topic):
        def record(msg):
            with self.lock:
                if topic == names.PLAN:
                    self.seen[topic].append(msg.plan_id)
                elif topic == names.ABORT:
                    self.seen[topic].append(f'{msg.source}: {msg.reason}')
                elif topic == names.VEHICLE_STATE:
                    if msg.header.frame_id == MARK:   # the probe's own states are not marked
                        self.seen[topic].append(MARK)
                else:
                    self.seen[topic].append(int(msg.value))
        return record

    def _on_msdv(self, m: MsdvState) -> None:
        self.msdv = m
        self.max_samples = max(self.max_samples, int(m.samples))

    def _on_diag(self, m: DiagnosticArray) -> None:
        for s in m.status:
            self.diag[s.name] = {'message': s.message,
                                 'values': {kv.key: kv.value for kv in s.values}}

    def status(self) -> dict:
        with self.lock:
            seen = {t: list(v) for t, v in self.seen.items()}
        return {'seen': seen, 'ratings': list(self.ratings), 'max_samples': self.max_samples,
                'msdv': self.msdv is not None, 'diag': dict(self.diag),
                'services': {n: c.service_is_ready() for n, c in self.triggers.items()}
                | {names.MISC_SUBMIT: self.submit.service_is_ready()},
                'state_subscribers': self.state_pub.get_subscription_count()}

    def positive(self) -> dict:
        out = {}
        for i in range(150):   # 3 s of 50 Hz states
            m = VehicleState(ax_mps2=0.4, ay_mps2=-0.3)
            m.header.stamp = to_stamp(1000.0 + i / 50.0)
            self.state_pub.publish(m)
            time.sleep(0.02)
        deadline = time.monotonic() + 10
        while self.max_samples == 0 and time.monotonic() < deadline:
            time.sleep(0.1)
        out['max_samples'] = self.max_samples
        for n, c in self.triggers.items():
            c.wait_for_service(timeout_sec=10)
            r = _wait(c.call_async(Trigger.Request()), 10)
            out[n] = None if r is None else {'success': r.success, 'message': r.message}
        self.submit.wait_for_service(timeout_sec=10)
        r = _wait(self.submit.call_async(SubmitMisc.Request(
            value=3, source=MiscRating.SOURCE_SERVICE)), 10)
        out[names.MISC_SUBMIT] = None if r is None else {'accepted': r.accepted,
                                                         'message': r.message}
        deadline = time.monotonic() + 5
        while not any(v == 3 for v, _ in self.ratings) and time.monotonic() < deadline:
            time.sleep(0.1)
        out['ratings'] = list(self.ratings)
        return out


def run_probe() -> int:
    from road2track_ros.node_main import init_vehicle_graph

    init_vehicle_graph([])
    node = Probe()
    stop = _spin_in_thread(node)
    for line in sys.stdin:
        cmd = line.strip()
        if cmd == 'status':
            _emit(node.status())
        elif cmd == 'positive':
            _emit(node.positive())
        elif cmd == 'quit':
            break
    stop()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


# -- rogue -------------------------------------------------------------------------------------
def run_rogue(domains: list[int], seconds: float) -> int:
    sides = []
    for d in domains:
        ctx = Context()
        rclpy.init(args=[], context=ctx, domain_id=d)
        node = Node(f'rogue_{d}', context=ctx)
        pubs = {t: node.create_publisher(ty, t, p) for t, ty, p in TOPICS}
        clients = {n: node.create_client(Trigger, n) for n in TRIGGERS}
        clients[names.MISC_SUBMIT] = node.create_client(SubmitMisc, names.MISC_SUBMIT)
        stop = _spin_in_thread(node, ctx)
        sides.append((d, ctx, node, pubs, clients, stop, {n: 0 for n in clients},
                      {n: False for n in clients}, []))
    plan = Plan(plan_id=MARK, sha256='0' * 64, ts_s=0.1,
                points=[PlanPoint(t_s=0.1 * i, x_m=500.0 + i, v_mps=30.0) for i in range(20)])
    end = time.monotonic() + seconds
    next_call = time.monotonic() + 1.0
    sent = 0
    while time.monotonic() < end:
        for _d, _ctx, _node, pubs, clients, _stop, _answered, ready, futures in sides:
            if sent % 20 == 0:
                pubs[names.PLAN].publish(plan)
            pubs[names.ABORT].publish(Abort(source=Abort.SOURCE_OPERATOR, reason=MARK))
            st = VehicleState(ax_mps2=5.0, ay_mps2=5.0, speed_mps=30.0)
            st.header.frame_id = MARK
            st.header.stamp = to_stamp(time.time())
            pubs[names.VEHICLE_STATE].publish(st)
            pubs['misc/input'].publish(MiscRating(value=ROGUE_MISC))
            if time.monotonic() >= next_call:
                for n, c in clients.items():
                    ready[n] = ready[n] or c.service_is_ready()
                    req = (SubmitMisc.Request(value=ROGUE_MISC,
                                              source=MiscRating.SOURCE_SERVICE)
                           if n == names.MISC_SUBMIT else Trigger.Request())
                    # call even when not ready: a server that is there but undiscovered by
                    # the client would still be asked
                    futures.append((n, c.call_async(req)))
        if time.monotonic() >= next_call:
            next_call += 1.0
        sent += 1
        time.sleep(0.02)
    time.sleep(1.0)
    report = {}
    for d, ctx, node, pubs, _clients, stop, answered, ready, futures in sides:
        for n, f in futures:
            if f.done() and f.result() is not None:
                answered[n] += 1
        report[str(d)] = {'sent': sent, 'ready': ready, 'answered': answered,
                          'matched': {t: p.get_subscription_count() for t, p in pubs.items()}}
        stop()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    _emit(report)
    return 0


# -- positive control --------------------------------------------------------------------------
def run_control(domains: list[int], seconds: float) -> int:
    report, sides = {}, []
    for d in domains:
        ctx = Context()
        rclpy.init(args=[], context=ctx, domain_id=d)
        node = Node(f'netns_control_{d}', context=ctx)
        got = {t: 0 for t, _, _ in TOPICS}
        calls = {n: 0 for n in (*TRIGGERS, names.MISC_SUBMIT)}
        report[str(d)] = {'received': got, 'calls': calls}
        for topic, ty, profile in TOPICS:
            node.create_subscription(ty, topic, _counter(got, topic), profile)
        for n in TRIGGERS:
            node.create_service(Trigger, n, _served(calls, n))
        node.create_service(SubmitMisc, names.MISC_SUBMIT, _served(calls, names.MISC_SUBMIT))
        sides.append((ctx, node, _spin_in_thread(node, ctx)))
    time.sleep(seconds)
    _emit(report)
    for ctx, node, stop in sides:
        stop()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return 0


def _counter(got, topic):
    def count(msg):
        if _is_rogue(topic, msg):
            got[topic] += 1
    return count


def _served(calls, name):
    def serve(_req, resp):
        calls[name] += 1
        if hasattr(resp, 'accepted'):
            resp.accepted, resp.message = False, 'positive control'
        else:
            resp.success, resp.message = False, 'positive control'
        return resp
    return serve


def run_listen(address: str, ports: list[int], seconds: float) -> int:
    import selectors
    import socket

    sel = selectors.DefaultSelector()
    for port in ports:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((address, port))
        sock.setblocking(False)
        sel.register(sock, selectors.EVENT_READ)
    counts: dict[str, int] = {}
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        for key, _ in sel.select(timeout=min(0.2, left)):
            try:
                _data, (src, _port) = key.fileobj.recvfrom(65536)
            except BlockingIOError:
                continue
            counts[src] = counts.get(src, 0) + 1
    _emit(counts)
    return 0


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument('mode', choices=('probe', 'rogue', 'control', 'listen'))
    p.add_argument('--domains', default='')
    p.add_argument('--seconds', type=float, default=10.0)
    p.add_argument('--address', default='')
    p.add_argument('--ports', default='')
    a = p.parse_args()
    if a.mode == 'probe':
        return run_probe()
    if a.mode == 'listen':
        return run_listen(a.address, [int(x) for x in a.ports.split(',')], a.seconds)
    domains = [int(d) for d in a.domains.split(',') if d]
    if a.mode == 'rogue':
        return run_rogue(domains, a.seconds)
    return run_control(domains, a.seconds)


if __name__ == '__main__':
    sys.exit(main())
