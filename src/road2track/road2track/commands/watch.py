"""``road2track watch``: the experimenter's live terminal view of a run.

Subscribes ``msdv/state`` (running MSDV per axis), ``misc/rating`` (the latest MISC) and
``/diagnostics`` (the CAN bridge's bus status and every other node's) and redraws at ``--rate``
(default 2 Hz) with rich.  ``--once`` prints one frame (after the first ``msdv/state`` or at the
end of ``--duration``) and exits: 0 if MSDV arrived, 1 if not.

On the experimenter's laptop it joins the experimenter domain (default id 73, subnet discovery),
where ``experimenter_relay_node`` republishes the vehicle graph's status one way; it never sees
the vehicle graph itself (road2track_ros.domains).  ``--domain-id`` picks another experimenter
domain; ``--vehicle`` watches the vehicle graph directly, on the vehicle PC (``ROS_DOMAIN_ID``,
the vehicle graph's loopback-only Fast DDS profile, like every vehicle-graph process).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

from msdv_monitor_node import AxisView, WatchModel, render
from road2track_interfaces.msg import MiscRating, MsdvState
from road2track_ros import domains, names, qos
from road2track_ros.diagnostics import from_msg
from road2track_ros.node_main import init_vehicle_graph

NAME = 'watch'
HELP = 'live terminal view: MSDV per axis, latest MISC, bus and node status'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this command's arguments to ``parser``."""
    parser.add_argument('--domain-id', type=int, default=None,
                        help='experimenter domain id to watch (default 73, the relay\'s '
                             'experimenter.domain_id)')
    parser.add_argument('--vehicle', action='store_true',
                        help='watch the vehicle graph directly (on the vehicle PC: '
                             '$ROS_DOMAIN_ID, loopback-only profile) instead of the experimenter '
                             'domain')
    parser.add_argument('--namespace', default='',
                        help='namespace of the suite\'s topics, e.g. /car (default: none)')
    parser.add_argument('--rate', type=float, default=2.0,
                        help='screen refreshes per second (default 2; at least 1)')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='exit after S seconds (with --once: wait at most S s, default 10)')
    parser.add_argument('--once', action='store_true',
                        help='print one frame and exit (0 if msdv/state arrived, else 1)')
    parser.add_argument('--stale', type=float, default=3.0, metavar='S',
                        help='mark inputs older than S seconds as stale (default 3)')


def _topic(ns: str, name: str) -> str:
    if name.startswith('/') or not ns:
        return name
    return ns.rstrip('/') + '/' + name


def run(args: argparse.Namespace) -> int:
    """Run the watch view until Ctrl-C, ``--duration`` or (``--once``) one frame."""
    problem = _bad_args(args)
    if problem:
        print(f'road2track watch: {problem}', file=sys.stderr)
        return 2
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rich.console import Console

    try:
        domain = join_domain(args)
    except domains.DomainError as e:
        print(f'road2track watch: {e}', file=sys.stderr)
        return 2
    model = WatchModel(domain_id=domain, stale_s=args.stale)
    node = None
    console = Console()
    try:
        node = rclpy.create_node('road2track_watch')
        _subscribe(node, args.namespace, model)
        if not args.once:
            _live(node, model, args, console)
            return 0
        limit = args.duration if args.duration is not None else 10.0
        _spin_once_view(node, model, limit)
        console.print(render(model))
        if model.msdv_received is None:
            print(f'road2track watch: no msdv/state on domain {domain} within {limit:g} s',
                  file=sys.stderr)
            return 1
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def _bad_args(args: argparse.Namespace) -> str:
    """Return what is wrong with the options ('' if nothing)."""
    if args.rate < 1.0:
        return '--rate must be at least 1 per second'
    if args.domain_id is not None and not 0 <= args.domain_id <= 101:
        return f'--domain-id expected 0-101, got {args.domain_id}'
    if args.vehicle and args.domain_id is not None:
        return '--vehicle and --domain-id exclude each other'
    return ''


def join_domain(args: argparse.Namespace) -> int:
    """Init rclpy on the watched domain and return its id.

    :raises road2track_ros.domains.DomainError: the vehicle graph cannot be joined.
    """
    import rclpy

    if args.vehicle:
        domain = domains.vehicle_domain_id()
        # the vehicle graph's loopback-only profile, like every vehicle-graph process
        init_vehicle_graph([])
        return domain
    domain = domains.EXPERIMENTER_DOMAIN_ID if args.domain_id is None else args.domain_id
    env = domains.experimenter_environ(domain)
    for var in set(os.environ) - set(env):
        del os.environ[var]   # e.g. the vehicle graph's profile, if this shell carried it
    os.environ.update(env)
    rclpy.init(args=[], domain_id=domain)
    return domain


def _subscribe(node: Any, namespace: str, model: Any) -> None:
    """Feed ``model`` from msdv/state, misc/rating and /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray

    def on_msdv(m: MsdvState) -> None:
        model.set_msdv([AxisView(a.axis, a.weighting, a.k, a.msdv, a.rms) for a in m.axes],
                       m.msdv_total, m.duration_s, m.samples, m.rejected_samples, m.restarts)

    def on_misc(m: MiscRating) -> None:
        s = m.session
        model.set_misc(m.value, m.source, m.minute_index, m.run_time_s,
                       f'{s.participant_id} {s.condition} run {s.run_id}'.strip())

    def on_diag(m: DiagnosticArray) -> None:
        for st in map(from_msg, m.status):
            model.set_status(st.name, int(st.level), st.message, dict(st.values))

    node.create_subscription(MsdvState, _topic(namespace, names.MSDV_STATE), on_msdv,
                             qos.STATUS)
    node.create_subscription(MiscRating, _topic(namespace, names.MISC_RATING), on_misc,
                             qos.EVENTS)
    node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, on_diag, qos.STATUS)


def _spin_once_view(node: Any, model: Any, limit: float) -> None:
    """Spin until the first msdv/state (at most ``limit`` s), then a moment more."""
    import rclpy

    start = time.monotonic()
    while model.msdv_received is None and time.monotonic() - start < limit:
        rclpy.spin_once(node, timeout_sec=0.05)
    # a moment more for the 1 Hz diagnostics, the latched ratings and the discovery of
    # their publishers (which can take a couple of seconds on a busy machine)
    settle = time.monotonic() + min(3.0, max(0.0, limit - (time.monotonic() - start)))
    while time.monotonic() < settle:
        rclpy.spin_once(node, timeout_sec=0.05)


def _live(node: Any, model: Any, args: argparse.Namespace, console: Any) -> None:
    """Redraw the view ``args.rate`` times a second until ``args.duration`` (or Ctrl-C)."""
    import rclpy
    from rich.live import Live

    start = time.monotonic()
    period = 1.0 / args.rate
    with Live(render(model), console=console, refresh_per_second=args.rate,
              screen=False) as live:
        next_draw = time.monotonic()
        while args.duration is None or time.monotonic() - start < args.duration:
            rclpy.spin_once(node, timeout_sec=min(0.05, period))
            if time.monotonic() >= next_draw:
                live.update(render(model))
                next_draw += period
