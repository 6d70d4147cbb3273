"""Step 3 of the demo: the closed-loop drive.

The nodes of ``launch/demo.launch.xml`` started as processes in a ROS domain of their own, on
wall-clock or simulated time, watched by :class:`~road2track.demo.monitor.DemoMonitor` until
the plan is driven (or a limit is reached).
"""

from __future__ import annotations

from dataclasses import replace
import math
import os
from pathlib import Path
import socket
import time
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from std_srvs.srv import Trigger

from road2track.bringup import launch_xml
from road2track.bringup.launch import Launcher, LaunchError, NodeSpec
from road2track.demo.monitor import (
    MISC_GATE_STATUS,
    PLANNER_STATUS,
    RECORDER_STATUS,
    VEHICLE_STATUS,
    DemoMonitor,
)
from road2track.demo.settings import (
    PARTICIPANT,
    RUN_NAME,
    DemoError,
    DemoSettings,
    Progress,
    load_sim_params,
)
from road2track_core.can import start_remote_server
from road2track_core.io import load_plan
from road2track_ros import (
    DOMAIN,
    DomainError,
    apply_vehicle_discovery,
    reserve_free_domain,
    vehicle_domain_id,
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _specs(out: Path, plan: Path, sha: str, url: str, x0: float, y0: float, psi0: float,
           duration_s: float, profile: str, participant: str = PARTICIPANT,
           use_sim_time: bool = False) -> list[NodeSpec]:
    """Return the demo's nodes, read from ``share/road2track/launch/demo.launch.xml``.

    That file includes ``vehicle.launch.xml``, the vehicle PC's bringup, so every demo run
    starts the vehicle graph from the same launch files ``ros2 launch`` reads.
    """
    try:
        return launch_xml.load(launch_xml.launch_file('road2track', 'demo.launch.xml'), {
            'plan_file': plan, 'plan_sha256': sha, 'bus_remote_url': url,
            'x0_m': float(x0), 'y0_m': float(y0), 'psi0_rad': float(psi0),
            'participant': participant, 'run_id': f'{participant}-s1-test-track-demo',
            'planned_duration_s': float(duration_s), 'recording': out / RUN_NAME,
            'misc_dir': out / 'misc', 'profile': profile,
            'use_sim_time': 'true' if use_sim_time else 'false'})
    except launch_xml.LaunchFileError as e:
        raise LaunchError(str(e)) from e


#: /clock step of a simulated-time demo [s]: 25 vehicle-bus periods per lock-step round. The
#: vehicle steps every 20 ms of it and the bridge decodes and stamps every frame at its own
#: time and runs every streaming cycle due in it (can_bridge_node.simtime); only the bridge's
#: frames reach the vehicle at the step's start, 0.5 s late at most, well inside the 8 s of
#: plan streamed ahead and the follower's 1 s command timeout.
SIM_CLOCK_STEP_S = 0.5


#: Wall time the simulated clock may stand still during the drive before the demo gives up [s]
CLOCK_STALL_S = 60.0


#: Parameters a simulated-time demo sets on top of the launch files': the bridge does not
#: republish every raw frame on can/rx and can/tx (200 messages per simulated second the
#: recorder would take at N times the rate); vehicle/state and everything else is recorded.
SIM_TIME_OVERRIDES = {'can_bridge_node': {'publish.frames': False}}


def with_sim_params(specs: list[NodeSpec], params: dict[str, Any]) -> list[NodeSpec]:
    """Return ``specs`` with ``params`` set on the simulated vehicle (over its params file)."""
    return [replace(s, parameters={**s.parameters, **params})
            if s.executable == 'vehicle_sim_node' else s for s in specs]


def with_area(specs: list[NodeSpec], plan: Path, area_file: Path | None = None,
              area_frame: str | None = None) -> list[NodeSpec]:
    """Return ``specs`` with the test area set on every node that simulates or guards it.

    The simulated vehicle drives on the plan's own area (``sim.area`` = the plan file; the
    paper's rectangle if the plan records none). The bridge guards the plan's area: the one
    recorded in ``plan.expected_file`` (the plan), and with ``area_file`` (``--area``) that
    file as ``safety.area_file`` / ``safety.area_frame`` too (the bridge checks that both are
    the same area).
    """
    bridge = ({'safety.area_file': str(area_file), 'safety.area_frame': area_frame or 'enu'}
              if area_file is not None else {})
    own = {'vehicle_sim_node': {'sim.area': str(plan)}, 'can_bridge_node': bridge}
    return [replace(s, parameters={**s.parameters, **own.get(s.executable, {})})
            if own.get(s.executable) else s for s in specs]


def sim_time_specs(specs: list[NodeSpec], speed: float) -> list[NodeSpec]:
    """Return ``specs`` on simulated time: ``clock_node`` first, ``use_sim_time`` for each.

    The launch files pass ``use_sim_time`` to their nodes already (launch argument); this sets
    it on every ROS node of ``specs`` as well, with :data:`SIM_TIME_OVERRIDES`.
    """
    clock = NodeSpec(name='sim_clock', executable='clock_node', package='vehicle_sim_node',
                     parameters={'clock.speed': float(speed),
                                 'clock.step_s': SIM_CLOCK_STEP_S})
    return [clock] + [replace(s, parameters={**s.parameters, 'use_sim_time': True,
                                             **SIM_TIME_OVERRIDES.get(s.name, {})})
                      if s.ros else s for s in specs]


#: Drive time the graph runs on after the car stood at the plan's end [s] (the weighted
#: signal of the final stop fades in it). On simulated time the clock is then stopped first, so
#: the recording ends there at every speed; otherwise the clock ran on while the nodes shut
#: down (at 15x a second of shutdown is 15 s of standstill), and MSDV_x of a short drive, which
#: counts the Wf response to the final stop, depended on the machine's speed (up to 6 % on a
#: 40 s drive).
SETTLE_S = 3.0


def _settle(mon: DemoMonitor, launcher: Launcher, sim_time: bool) -> None:
    """End the drive :data:`SETTLE_S` of drive time after its end, the same at every speed."""
    mon.spin_drive(SETTLE_S)
    if sim_time:
        launcher.stop('sim_clock')  # simulated time stops: nothing more is driven or recorded
    mon.spin(1.0)  # the last MSDV, ratings and frames reach the recorder


def drive_plan(plan_path: Path, out: Path, settings: DemoSettings, progress: Progress,
               launcher: Launcher, participant: str = PARTICIPANT) -> dict[str, Any]:
    """Drive ``plan_path`` in closed loop with every node; return drive statistics."""
    plan = load_plan(plan_path)
    domain = own_domain(launcher, progress)  # a graph of its own: a free, empty domain
    server = start_remote_server(port=_free_port())
    progress(f'  CAN bus: python-can-remote server at {server.url}')
    apply_vehicle_discovery()
    rclpy.init()
    mon = None
    stats: dict[str, Any] = {}
    try:
        mon = DemoMonitor(sim_time=settings.speed is not None)
        specs = _specs(out, plan_path, plan.sha256, server.url, plan.x_m[0], plan.y_m[0],
                       plan.psi_rad[0], plan.duration_s, settings.profile, participant,
                       use_sim_time=settings.speed is not None)
        specs = with_area(specs, plan_path, settings.area, settings.area_frame)
        if settings.sim_params is not None:
            specs = with_sim_params(specs, load_sim_params(Path(settings.sim_params)))
        if settings.speed is not None:
            specs = sim_time_specs(specs, settings.speed)
        _start_graph(mon, specs, out, settings, progress, launcher)
        _start_planner(mon, plan.duration_s, settings.speed, progress)
        stats = _watch_drive(mon, plan.duration_s, settings, progress, launcher, out)
        _settle(mon, launcher, sim_time=settings.speed is not None)
        if settings.speed is None:
            stats['vehicle_timing'] = vehicle_timing(mon.status(VEHICLE_STATUS))
    except ExternalShutdownException as e:  # Ctrl-C reached rclpy's signal handler
        raise KeyboardInterrupt from e
    finally:
        codes = launcher.stop_all(last=('recorder',))
        stats['exit_codes'] = codes
        if mon is not None:
            mon.close()
        rclpy.try_shutdown()
        server.close()
        domain.release()
    if codes.get('recorder') not in (0, None):
        repaired = launcher.repair_recording('recorder')  # done by stop_all; what it said
        raise DemoError(f'the recorder exited with status {codes["recorder"]}'
                        f'{"; " + repaired if repaired else ""}:\n{launcher.tail("recorder")}')
    return stats


class OwnDomain:
    """The demo's own ROS domain: reserved, checked empty, set for this process and the nodes.

    :meth:`release` frees it and gives this process its ``ROS_DOMAIN_ID`` back.
    """

    def __init__(self, lease: Any, previous: str | None) -> None:
        self.lease, self.previous = lease, previous
        self.domain_id = lease.domain_id

    def release(self) -> None:
        """Free the domain; restore ``ROS_DOMAIN_ID``."""
        self.lease.release()
        if self.previous is None:
            os.environ.pop(DOMAIN, None)
        else:
            os.environ[DOMAIN] = self.previous


def own_domain(launcher: Launcher, progress: Progress) -> OwnDomain:
    """Put the demo's graph on a ROS domain of its own; return it.

    The domain (:func:`road2track_ros.domains.reserve_free_domain`) has no participant of this
    machine on it and is reserved against other runs. Never this shell's ``ROS_DOMAIN_ID`` (a
    vehicle PC's session may run there) nor 0 or the experimenter's 73: two demos at once, or a
    demo beside a session, share no topic.

    :raises DemoError: no free domain.
    """
    previous = os.environ.get(DOMAIN)
    try:
        shell = vehicle_domain_id()
    except DomainError:
        shell = 0
    try:
        lease = reserve_free_domain(exclude={0, shell})
    except DomainError as e:
        raise DemoError(f'the demo needs a ROS domain of its own: {e}') from e
    os.environ[DOMAIN] = launcher.env[DOMAIN] = str(lease.domain_id)
    progress(f'  ROS domain {lease.domain_id}: a graph of its own (empty when checked, '
             f'reserved for this run; this shell\'s domain {shell} is left alone)')
    return OwnDomain(lease, previous)


def vehicle_timing(status: Any) -> dict[str, float]:
    """Return how the simulated vehicle kept real time (its ``vehicle_sim: follower`` status).

    ``max_late_ms``: the longest the host stalled it (it then caught up, its frames stamped
    with the times of their steps, ``vehicle_sim_node.runner``); ``lost_s``: the time
    it lost to stalls too long to catch up (its drive is that much longer); ``overruns``: its
    late steps.  Empty without a status.
    """
    if status is None:
        return {}
    v = status.values
    return {'max_late_ms': float(v.get('max_late_ms', 'nan')),
            'lost_s': float(v.get('lost_s', 'nan')), 'overruns': int(v.get('overruns', 0))}


def _start_graph(mon: DemoMonitor, specs: list[NodeSpec], out: Path, settings: DemoSettings,
                 progress: Progress, launcher: Launcher) -> None:
    """Start every node; return once the loop is closed.

    Closed: vehicle states, the planner's service, the recorder writing states, and the bridge
    hearing the MISC logger (before that it would not engage).
    """
    for spec in specs:
        launcher.start(spec)
        progress(f'  started {spec.name} ({spec.executable}), log {out / "logs"}/'
                 f'{spec.name}.log')
    # wait for the loop to close: vehicle states from the bridge, the planner, the recorder
    deadline = time.monotonic() + settings.start_timeout_s
    while time.monotonic() < deadline:
        mon.spin(0.2)
        launcher.check()
        gate = mon.status(MISC_GATE_STATUS)
        if (mon.states > 25 and mon.start_client.service_is_ready()
                and mon.status(RECORDER_STATUS) is not None
                and gate is not None and gate.values.get('alive') == 'True'):
            if _recording_states(mon.status(RECORDER_STATUS).values):
                break
    else:
        raise DemoError(
            f'the nodes did not come up within {settings.start_timeout_s:.0f} s (vehicle '
            f'states seen: {mon.states}, planner service ready: '
            f'{mon.start_client.service_is_ready()}, recorder status: '
            f'{mon.status(RECORDER_STATUS)}, the bridge on the MISC logger: '
            f'{mon.status(MISC_GATE_STATUS)}); see the logs in {out / "logs"}')
    mon.spin(1.0)


def _recording_states(rec: dict[str, Any]) -> bool:
    """True once the recorder (its status values) has written vehicle states.

    Subscribed is not matched: under load the recorder's subscriptions can wait seconds for
    the bridge's publisher, and a drive started then lost its first seconds (one run's
    recording began as the car pulled away, and its MSDV_x was 8 % higher than the same drive
    recorded from standstill).
    """
    silent = rec.get('silent_topics')
    return int(rec.get('topics', 0)) >= 6 and silent is not None and not any(
        t.endswith('/vehicle/state') for t in silent.split(','))


def _start_planner(mon: DemoMonitor, duration_s: float, speed: float | None,
                   progress: Progress) -> None:
    """Call ``planner/start``; from then on the monitor watches ``sim/truth``."""
    future = mon.start_client.call_async(Trigger.Request())
    end = time.monotonic() + 10
    while not future.done() and time.monotonic() < end:
        mon.spin(0.1)
    if not future.done() or not future.result().success:
        raise DemoError(f'planner/start failed: '
                        f'{future.result().message if future.done() else "no answer"}')
    mon.follow_truth()
    progress(f'  planner/start: {future.result().message}; driving '
             f'{duration_s:.0f} s in '
             + ('real time' if speed is None else
                f'simulated time at {speed:g}x' if speed else
                'simulated time, as fast as the nodes allow'))


class _StallGuard:
    """Give up when the drive's clock stands still for :data:`CLOCK_STALL_S` of wall time."""

    def __init__(self, t: float, logs: Path) -> None:
        self.last_t, self.last_wall = t, time.monotonic()
        self.logs = logs

    def check(self, now: float, t_start: float) -> None:
        """Note the clock at ``now``; :raises DemoError: it stood still too long."""
        if now > self.last_t:
            self.last_t, self.last_wall = now, time.monotonic()
        elif time.monotonic() - self.last_wall > CLOCK_STALL_S:
            raise DemoError(f'the simulated clock stood still for {CLOCK_STALL_S:.0f} s '
                            f'at t = {now - t_start:.1f} s of the drive (a lock-step '
                            f'participant stopped reporting); see the logs in {self.logs}')


def _progress_line(mon: DemoMonitor, t: float, duration_s: float, planner_state: str) -> str:
    """Return the drive's progress line at drive time ``t``."""
    st = mon.state
    pos = f'({st.x_m:5.1f}, {st.y_m:4.1f}) m' if st is not None and st.has_pose else '-'
    total = f'{mon.msdv.msdv_total:5.2f}' if mon.msdv is not None else '  -  '
    return (f'  t = {t:5.0f} s / {duration_s:.0f} s  '
            f'v = {st.speed_mps if st is not None else math.nan:4.1f} m/s  '
            f'pos = {pos}  MSDV_total = {total} m/s^1.5  '
            f'MISC = {mon.misc[-1] if mon.misc else "-"}  planner: {planner_state}')


#: A drive in which the car was never faster than this did not drive the plan [m/s].
MOVED_MPS = 0.5


def _watch_drive(mon: DemoMonitor, duration_s: float, settings: DemoSettings,
                 progress: Progress, launcher: Launcher, out: Path) -> dict[str, Any]:
    """Watch the drive until the plan's end (standstill), an abort or the limit; return stats."""
    wall_start = time.monotonic()
    t_start = mon.now()
    limit = duration_s + settings.extra_time_s
    stall = _StallGuard(t_start, out / 'logs')
    next_print = t_start
    stopped_since = None
    finished = False
    v_max = 0.0
    while mon.now() - t_start < limit:
        mon.spin(0.25)
        launcher.check()
        now = mon.now()
        stall.check(now, t_start)
        planner = mon.status(PLANNER_STATUS)
        planner_state = planner.values.get('state', '') if planner else ''
        if now >= next_print:
            next_print += 10.0
            progress(_progress_line(mon, now - t_start, duration_s, planner_state))
        if mon.aborts:
            progress(f'  abort: {mon.aborts[-1]}')
            break
        st = mon.state
        v_max = max(v_max, st.speed_mps if st is not None else 0.0)
        if planner_state in ('finished', 'aborted', 'stopped'):
            if st is not None and st.speed_mps < 0.2:
                stopped_since = stopped_since or now
                if now - stopped_since > 1.5:
                    finished = planner_state == 'finished' and v_max >= MOVED_MPS
                    break
            else:
                stopped_since = None
    stats = _drive_stats(mon, mon.now() - t_start, time.monotonic() - wall_start, finished,
                         limit)
    if v_max < MOVED_MPS:
        stats['note'] = (f'the car never moved (at most {v_max:.2f} m/s): the bridge did not '
                         f'stream the plan; see {out / "logs" / "can_bridge_node.log"}')
    return stats


def _drive_stats(mon: DemoMonitor, driven: float, wall: float, finished: bool,
                 limit: float) -> dict[str, Any]:
    stats = {'driven_s': driven, 'driven_wall_s': wall,
             'speed_achieved': driven / wall if wall > 0 else 0.0,
             'finished': finished,
             'aborts': list(mon.aborts), 'misc_ratings': list(mon.misc),
             'vehicle_states_seen': mon.states,
             'msdv_total_live': mon.msdv.msdv_total if mon.msdv is not None else None}
    if not finished:
        stats['note'] = ('the drive did not reach the end of the plan'
                         + (f' (abort: {mon.aborts[-1]})' if mon.aborts else
                            f' within {limit:.0f} s'))
    return stats
