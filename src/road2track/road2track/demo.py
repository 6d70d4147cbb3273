"""The closed-loop demo: an on-road drive recreated on the 175 m x 70 m track, end to end.

Steps (each printed as it happens):

1. **On-road drive**: the seeded synthetic urban drive of :mod:`road2track.onroad` written as a
   suite recording (``onroad.mcap``), or the first ``duration_s`` of a real on-road recording.
2. **Plan** it onto the track with :mod:`mpc_planner_node.pipeline` (the paper's MPC):
   ``plan.mcap``, ``plan_report.json``, ``plan.png``.
3. **Drive** it in closed loop: the CAN bus (a python-can-remote server on loopback), the
   simulated vehicle, the CAN bridge (streaming only this plan's SHA-256), the planner node,
   the MSDV monitor, the MISC logger with a scripted participant, and the recorder (the
   rosbag2 bag ``run/``), started as processes from ``launch/demo.launch.xml`` (which includes
   the vehicle PC's ``vehicle.launch.xml``) with the parameter files of ``config/demo``. By default
   the drive runs in real time: the bridge, the vehicle bus and the planner's targets are
   clocked by the wall clock, as on the vehicle. With ``speed`` it runs in simulated time:
   ``clock_node`` publishes ``/clock`` in steps of :data:`SIM_CLOCK_STEP_S`, in lock-step with
   the simulated vehicle, the bridge and the planner; every node (and the demo's own monitor)
   runs with ``use_sim_time``, so the drive is the same at whatever speed the machine reaches.
4. **Compare**: the paper's MSDV table (generated / % / simulated test-track / % / on-road, by
   :mod:`road2track_report.analysis`, the same numbers ``road2track report`` gives) and the
   figure of the driven path on the track (``path.png``).

:func:`run_demo` does it all and returns a :class:`DemoResult`. The rclpy parts are imported
inside the functions that need them.
"""

from __future__ import annotations

from collections.abc import Callable
import contextlib
from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path
import socket
import time
from typing import Any

from road2track.bringup.launch import Launcher, LaunchError, NodeSpec
from road2track.errors import ConfigError, Error

#: Participant id of the demo (on-road drive and simulated test-track run).
PARTICIPANT = 'P00'
#: The recording of the closed-loop drive, in the demo's folder.
RUN_NAME = 'run'  # a rosbag2 bag directory: run/metadata.yaml, run/run_0.mcap


class DemoError(Error, RuntimeError):
    """The demo could not finish (a component missing or failing); the message says which."""


class InputError(ConfigError, ValueError):
    """A file the demo was given is not what it needs (the message names it): exit status 2."""


@dataclass(frozen=True)
class DemoSettings:
    """What the demo does.

    :param out_dir: folder for every file of the run.
    :param duration_s: length of the on-road drive to recreate [s] (20-1800).
    :param seed: seed of the synthetic on-road drive.
    :param drive: a real on-road recording (bag or MCAP with ``vehicle/state``, or a CSV in the
        planner's format ``t, ax, ay[, v, yaw_rate]``) instead of the synthetic drive; its
        first ``duration_s`` are used.
    :param profile: susceptibility profile of the scripted participant.
    :param extra_time_s: the drive may last this much longer than the plan before the demo
        gives up [s] (stops take longer on the track).
    :param start_timeout_s: time allowed for the nodes to come up [s].
    :param speed: None: real time on the wall clock (as on the car); a factor (also < 1, 0 as
        fast as the nodes allow): simulated time, ``/clock`` from ``clock_node`` in lock-step
        with the vehicle, the bridge and the planner, every node with ``use_sim_time``.
    :param plan_cache: a folder of plans made before (:func:`cached_plan`): the plan of this
        on-road drive is taken from there if the planner's code is the same, else made and
        kept there. None: always plan.
    :param plan: drive this plan file instead of planning (the on-road drive of the table is
        ``drive``, else the plan's own reference, found beside the plan file).
    :param sim_params: a ROS parameter file for the simulated vehicle: its ``follower.*`` and
        ``vehicle.*`` parameters (:func:`load_sim_params`), e.g. a follower like the car's.

    ``duration_s`` None: the plan's length with ``plan``, the whole drive with ``drive``, else
    :data:`DEFAULT_DURATION_S`.
    """

    out_dir: Path
    duration_s: float | None = None
    seed: int = 1
    drive: Path | None = None
    profile: str = 'medium'
    extra_time_s: float = 60.0
    start_timeout_s: float = 60.0
    speed: float | None = None
    plan_cache: Path | None = None
    plan: Path | None = None
    sim_params: Path | None = None

    def __post_init__(self) -> None:
        if self.duration_s is not None and not 20.0 <= self.duration_s <= 1800.0:
            raise ValueError(f'duration_s: expected 20-1800 s, got {self.duration_s}')
        if self.drive is not None and not Path(self.drive).exists():
            raise FileNotFoundError(f'drive: no such recording: {self.drive}')
        if self.plan is not None and not Path(self.plan).is_file():
            raise FileNotFoundError(f'--plan: no such plan file: {self.plan}')
        if self.sim_params is not None:
            load_sim_params(Path(self.sim_params))
        if self.speed is not None and not (math.isfinite(self.speed)
                                           and 0 <= self.speed <= 1000):
            raise ValueError(f'speed: expected a rate factor 0-1000 (0: as fast as possible), '
                             f'got {self.speed}')
        if self.extra_time_s < 0 or self.start_timeout_s <= 0:
            raise ValueError('extra_time_s must be >= 0 and start_timeout_s > 0, got '
                             f'{self.extra_time_s}, {self.start_timeout_s}')
        from road2track_core.io.files import check_output_folder, check_own_folder

        # a folder that holds a user's files is refused (FileCheckError, a ValueError)
        check_output_folder('-o', self.out_dir)
        check_own_folder('-o', self.out_dir, 'demo')


#: Length of the synthetic on-road drive when no duration is given [s].
DEFAULT_DURATION_S = 180.0
#: Parameter groups of the simulated vehicle a ``sim_params`` file may set.
SIM_PARAM_GROUPS = ('follower.', 'vehicle.')


def _flatten(d: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = v
    return out


def load_sim_params(path: Path) -> dict[str, Any]:
    """Read the simulated vehicle's ``follower.*`` and ``vehicle.*`` parameters from a file.

    The file is a ROS parameter file (``<node name or /**>: {ros__parameters: {...}}``, dotted
    or nested names); each parameter must be one of ``vehicle_sim_node``'s in those groups, a
    number inside its declared range.

    :raises ValueError: the file is not such a file, or a parameter is unknown, of another
        group, not a number or out of range (the message names the file and the parameter).
    :raises FileNotFoundError: no such file.
    """
    import yaml

    from vehicle_sim_node.node import PARAMS

    where = f'--sim-params {path}'
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as e:
        raise ValueError(f'{where}: not YAML ({str(e).splitlines()[0]})') from e
    blocks = [v.get('ros__parameters') for v in doc.values()
              if isinstance(v, dict)] if isinstance(doc, dict) else []
    if not blocks or not all(isinstance(b, dict) for b in blocks):
        raise ValueError(f'{where}: expected a ROS parameter file (<node>: ros__parameters: '
                         '{follower.lookahead_min_m: 3.0, ...})')
    rows = {p.name: p for p in PARAMS if p.name.startswith(SIM_PARAM_GROUPS)}
    params: dict[str, Any] = {}
    for b in blocks:
        params.update(_flatten(b))
    for name, value in params.items():
        p = rows.get(name)
        if p is None:
            raise ValueError(f'{where}: {name} is not a parameter of the simulated vehicle\'s '
                             f'follower or model (expected one of {", ".join(sorted(rows))})')
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(
            value)
        lo = -math.inf if p.min_value is None else p.min_value
        hi = math.inf if p.max_value is None else p.max_value
        if name.startswith('vehicle.'):
            lo = max(lo, 1e-9)  # masses, inertia, lengths, stiffnesses
        if not ok or not lo <= value <= hi:
            raise ValueError(f'{where}: {name} = {value!r}; expected a number in [{lo:g}, '
                             f'{hi:g}] ({p.description})')
        params[name] = float(value)
    return params


@dataclass
class DemoResult:
    """Everything the demo produced."""

    out_dir: Path
    onroad: Path
    plan: Path
    run: Path
    figure: Path
    table: Any = None
    table_text: str = ''
    drive: dict[str, Any] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    participant: str = PARTICIPANT

    def summary(self) -> dict[str, Any]:
        """Return a JSON-ready summary (paths, drive statistics, the table)."""
        table = [] if self.table is None else json.loads(self.table.to_json(orient='records'))
        return {'files': self.files, 'drive': self.drive, 'msdv_table': table,
                'notes': self.notes}


Progress = Callable[[str], None]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def onroad_participant(src: Path) -> str:
    """Return the participant id of an on-road recording, or the demo's own.

    The recording's id is used if the MISC logger accepts it (``P`` and 2-3 digits).
    """
    import re

    from road2track_core.io import bag, mcap_io

    first = bag.mcap_files(src)[0]
    meta = mcap_io.read_metadata(first) if mcap_io.is_complete(first) else {}
    pid = meta.get('road2track.session', {}).get('participant_id', '')
    return pid if re.fullmatch(r'P\d{2,3}', pid) else PARTICIPANT


def trim_recording(src: Path, dst: Path, duration_s: float,
                   participant_id: str | None = None) -> Path:
    """Copy the first ``duration_s`` of a recording (from its first ``vehicle/state``).

    Metadata records are copied; the session's ``planned_duration_s`` becomes ``duration_s``
    and its condition ``on-road``; a recording without a session record gets one (with
    ``participant_id``, default the recording's or the demo's).
    """
    from recorder_node.recorder import SESSION_RECORD, session_record
    from recorder_node.replay import iter_raw

    from road2track_core.io import bag, mcap_io

    first = bag.mcap_files(src)[0]
    meta = mcap_io.read_metadata(first) if mcap_io.is_complete(first) else {}
    pid = participant_id or onroad_participant(src)
    session = meta.get(SESSION_RECORD) or session_record(
        pid, 'on-road', 1, f'{pid}-on-road-{Path(src).stem}', duration_s)
    meta[SESSION_RECORD] = {**session, 'participant_id': pid, 'condition': 'on-road',
                            'planned_duration_s': repr(float(duration_s)),
                            'trimmed_from': str(src)}
    t0 = None
    with mcap_io.Writer(dst, metadata=meta) as w:
        for m in iter_raw(src):
            if m.topic.endswith('vehicle/state') and t0 is None:
                t0 = m.log_time_ns
            if t0 is not None and m.log_time_ns - t0 > duration_s * 1e9:
                break
            w.channel(m.topic, m.type_name, m.qos)
            w.write(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns)
    if t0 is None:
        raise DemoError(f'{src}: no vehicle/state messages; not an on-road recording')
    return dst


def plan_drive(onroad: Path, out_dir: Path, duration_s: float, progress: Progress) -> Path:
    """Plan ``onroad`` onto the track; return the plan file (report and figure beside it)."""
    from mpc_planner_node.pipeline import plan_files, write_outputs

    last = [-1]
    t0 = time.monotonic()

    def on_progress(done: int, total: int) -> None:
        pct = int(100 * done / max(total, 1))
        if pct // 20 > last[0]:
            last[0] = pct // 20
            progress(f'  planning: {pct:3d} % ({done}/{total} MPC steps, '
                     f'{time.monotonic() - t0:.0f} s)')

    out = plan_files([str(onroad)], progress=on_progress, max_duration_s=duration_s,
                     plan_id=f'demo-{onroad.stem}')
    plan = out_dir / 'plan.mcap'
    write_outputs(out, plan, report_path=out_dir / 'plan_report.json',
                  figure_path=out_dir / 'plan.png')
    rep = out.report['msdv_mps1_5']
    progress(f'  plan: {out.report["n_points"]} points, {out.report["duration_s"]:.0f} s, '
             f'MSDV_total generated {rep["total"]["generated"]:.2f} vs road '
             f'{rep["total"]["road"]:.2f} m/s^1.5 ({rep["total"]["difference_pct"]:+.0f} %; '
             f'ISO 2631-1, unfiltered; the reference filters kept '
             f'{rep["total"]["reference_kept_pct"]:.0f} %), '
             f'{time.monotonic() - t0:.0f} s')
    return plan


#: The files of a plan (:func:`plan_drive` writes them into the demo's folder).
PLAN_FILES = ('plan.mcap', 'plan_report.json', 'plan.png')


def default_plan_cache() -> Path:
    """Return the plan cache of the benchmarks and tests: ``$XDG_CACHE_HOME/road2track/...``.

    (``~/.cache/road2track/demo_plans`` when ``XDG_CACHE_HOME`` is not set.)
    """
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'road2track' / 'demo_plans'


def plan_cache_key(onroad: Path) -> str:
    """Return the key of the plan of ``onroad``: a digest of the recording and of the code.

    The code is every Python file of the planner (``mpc_planner_node``) and the modules of
    ``road2track_core`` it uses (vehicle model, plan type, errors, vocabulary: the top-level
    ones, not the CAN codec), so a change there makes a new plan.
    """
    import hashlib

    import mpc_planner_node
    import road2track_core

    h = hashlib.sha256(Path(onroad).read_bytes())
    for pkg, pattern in ((mpc_planner_node, '**/*.py'), (road2track_core, '*.py')):
        root = Path(pkg.__file__).resolve().parent
        for f in sorted(root.glob(pattern)):
            h.update(f.relative_to(root).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:32]


def cached_plan(onroad: Path, out_dir: Path, duration_s: float, cache: Path,
                progress: Progress) -> tuple[Path, bool]:
    """Return the plan of ``onroad`` in ``out_dir``, from ``cache`` if it holds it.

    A plan not in ``cache`` is made (:func:`plan_drive`) and copied there.

    :returns: (the plan file in ``out_dir``, True if it came from the cache).
    """
    import shutil

    entry = Path(cache) / plan_cache_key(onroad)
    if all((entry / f).is_file() for f in PLAN_FILES):
        for f in PLAN_FILES:
            shutil.copyfile(entry / f, Path(out_dir) / f)
        progress(f'  plan: from the cache {entry} (same on-road drive, same planner code)')
        return Path(out_dir) / PLAN_FILES[0], True
    plan = plan_drive(onroad, out_dir, duration_s, progress)
    tmp = entry.with_name(entry.name + f'.tmp{os.getpid()}')
    tmp.mkdir(parents=True, exist_ok=True)
    for f in PLAN_FILES:
        shutil.copyfile(Path(out_dir) / f, tmp / f)
    try:
        tmp.rename(entry)
    except OSError:  # another run stored it first
        shutil.rmtree(tmp, ignore_errors=True)
    return plan, False


#: The /diagnostics statuses the demo steers by (road2track_ros.diagnostics names); it reads
#: their values (``topics``, ``state``), never the display message.
RECORDER_STATUS, PLANNER_STATUS = 'recorder: recording', 'mpc_planner: plan'
#: the bridge's view of the MISC logger: it drives only while the logger beats
MISC_GATE_STATUS = 'can_bridge: misc logger'
VEHICLE_STATUS = 'vehicle_sim: follower'


class _Monitor:
    """The demo's own view of the graph: progress, planner state, aborts."""

    def __init__(self, sim_time: bool = False) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        import rclpy
        from rclpy.parameter import Parameter
        from std_srvs.srv import Trigger

        from road2track_interfaces.msg import Abort, MiscRating, MsdvState, VehicleState
        from road2track_ros import names, qos

        # on simulated time the demo times the drive on /clock too (its limits and the final
        # standstill are then the same at every speed)
        self.node = rclpy.create_node('demo_monitor', parameter_overrides=[
            Parameter('use_sim_time', value=sim_time)])
        self.sim_time = sim_time
        self.state = None
        self.states = 0
        self.msdv = None
        self.misc: list[int] = []
        self.aborts: list[str] = []
        self.diag: dict[str, Any] = {}
        n = self.node
        self._state_sub = n.create_subscription(VehicleState, names.VEHICLE_STATE,
                                                self._on_state, qos.STREAM)
        n.create_subscription(MsdvState, names.MSDV_STATE, self._on_msdv, qos.STATUS)
        n.create_subscription(MiscRating, names.MISC_RATING,
                              lambda m: self.misc.append(int(m.value)), qos.EVENTS)
        n.create_subscription(Abort, names.ABORT,
                              lambda m: self.aborts.append(f'{m.source}: {m.reason}'),
                              qos.EVENTS)
        n.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos.STATUS)
        self.start_client = n.create_client(Trigger, names.PLANNER_START)

    def _on_state(self, msg: Any) -> None:
        self.state = msg
        self.states += 1

    def follow_truth(self) -> None:
        """Watch the drive on ``sim/truth`` (10 Hz) instead of ``vehicle/state`` (50 Hz).

        Once the loop is closed the demo needs the car's position and speed only for its
        progress lines and the final standstill; the simulated vehicle's noise-free state at a
        fifth of the rate costs the demo's process less (it shares the CPU with the nodes).
        """
        from road2track_interfaces.msg import VehicleState
        from road2track_ros import names, qos

        self.node.destroy_subscription(self._state_sub)
        self._state_sub = self.node.create_subscription(
            VehicleState, names.SIM_TRUTH, lambda m: setattr(self, 'state', m), qos.STREAM)

    def _on_msdv(self, msg: Any) -> None:
        self.msdv = msg

    def _on_diag(self, msg: Any) -> None:
        from road2track_ros.diagnostics import from_msg

        for s in map(from_msg, msg.status):
            self.diag[s.name] = s

    def spin(self, seconds: float) -> None:
        import rclpy

        end = time.monotonic() + seconds
        while True:
            rclpy.spin_once(self.node, timeout_sec=max(0.0, min(0.05, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def spin_drive(self, seconds: float, wall_limit_s: float = 30.0) -> None:
        """Spin for ``seconds`` of drive time (the node clock), at most ``wall_limit_s``."""
        t_end = self.now() + seconds
        wall_end = time.monotonic() + wall_limit_s
        while self.now() < t_end and time.monotonic() < wall_end:
            self.spin(0.05)

    def now(self) -> float:
        """Return the drive's time [s]: the node clock (``/clock`` on simulated time)."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def status(self, name: str) -> Any:
        """Return the latest status ``name`` (a ``road2track_core.status.Status``)."""
        return self.diag.get(name)

    def close(self) -> None:
        self.node.destroy_node()


def _specs(out: Path, plan: Path, sha: str, url: str, x0: float, y0: float, psi0: float,
           duration_s: float, profile: str, participant: str = PARTICIPANT,
           use_sim_time: bool = False) -> list[NodeSpec]:
    """Return the demo's nodes, read from ``share/road2track/launch/demo.launch.xml``.

    That file includes ``vehicle.launch.xml``, the vehicle PC's bringup, so every demo run
    starts the vehicle graph from the same launch files ``ros2 launch`` reads.
    """
    from road2track.bringup import launch_xml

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
    from dataclasses import replace

    return [replace(s, parameters={**s.parameters, **params})
            if s.executable == 'vehicle_sim_node' else s for s in specs]


def sim_time_specs(specs: list[NodeSpec], speed: float) -> list[NodeSpec]:
    """Return ``specs`` on simulated time: ``clock_node`` first, ``use_sim_time`` for each.

    The launch files pass ``use_sim_time`` to their nodes already (launch argument); this sets
    it on every ROS node of ``specs`` as well, with :data:`SIM_TIME_OVERRIDES`.
    """
    from dataclasses import replace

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


def _settle(mon: _Monitor, launcher: Launcher, sim_time: bool) -> None:
    """End the drive :data:`SETTLE_S` of drive time after its end, the same at every speed."""
    mon.spin_drive(SETTLE_S)
    if sim_time:
        launcher.stop('sim_clock')  # simulated time stops: nothing more is driven or recorded
    mon.spin(1.0)  # the last MSDV, ratings and frames reach the recorder


def drive_plan(plan_path: Path, out: Path, settings: DemoSettings, progress: Progress,
               launcher: Launcher, participant: str = PARTICIPANT) -> dict[str, Any]:
    """Drive ``plan_path`` in closed loop with every node; return drive statistics."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from road2track_core.can.transport import start_remote_server
    from road2track_core.io.plan_files import load_plan
    from road2track_ros.domains import apply_vehicle_discovery

    plan = load_plan(plan_path)
    domain = own_domain(launcher, progress)  # a graph of its own: a free, empty domain
    server = start_remote_server(port=_free_port())
    progress(f'  CAN bus: python-can-remote server at {server.url}')
    apply_vehicle_discovery()
    rclpy.init()
    mon = None
    stats: dict[str, Any] = {}
    try:
        mon = _Monitor(sim_time=settings.speed is not None)
        specs = _specs(out, plan_path, plan.sha256, server.url, plan.x_m[0], plan.y_m[0],
                       plan.psi_rad[0], plan.duration_s, settings.profile, participant,
                       use_sim_time=settings.speed is not None)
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
        from road2track_ros.domains import DOMAIN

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
    from road2track_ros.domains import (
        DOMAIN,
        DomainError,
        reserve_free_domain,
        vehicle_domain_id,
    )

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


def _start_graph(mon: _Monitor, specs: list[NodeSpec], out: Path, settings: DemoSettings,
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


def _start_planner(mon: _Monitor, duration_s: float, speed: float | None,
                   progress: Progress) -> None:
    """Call ``planner/start``; from then on the monitor watches ``sim/truth``."""
    from std_srvs.srv import Trigger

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


def _progress_line(mon: _Monitor, t: float, duration_s: float, planner_state: str) -> str:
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


def _watch_drive(mon: _Monitor, duration_s: float, settings: DemoSettings,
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


def _drive_stats(mon: _Monitor, driven: float, wall: float, finished: bool,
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


def msdv_table(onroad: Path, run: Path, plan: Path, participant: str = PARTICIPANT
               ) -> tuple[Any, str, list[str]]:
    """Return the paper's MSDV table (DataFrame), its text, and the analysis notes."""
    from road2track_report.analysis import Settings, analyse
    from road2track_report.runs import collect

    study = collect([str(onroad), str(run)], str(plan))
    a = analyse(study, Settings(example_participant=participant))
    # the study-level analyses (MISC_max fit, ANOVA) need more than one run: not news here
    notes = [n for n in a.notes if 'ANOVA' not in n and 'MISC_max fit' not in n]
    return a.table_one, format_table(a.table_one), notes + [
        f'{p.kind}: {p.detail} ({p.consequence})' for p in study.problems
        if p.kind not in ('no-misc', 'unpaired')]


ROW_NAMES = {'x': 'MSDV_x', 'y': 'MSDV_y', 'z': 'MSDV_z', 'yaw': 'MSDV_yaw',
             'roll': 'MSDV_roll', 'pitch': 'MSDV_pitch', 'total_all': 'MSDV_total (all)',
             'total': 'MSDV_total (x, y)'}


def format_table(table: Any) -> str:
    """Return the paper-style table text: generated / % / test-track / % / on-road."""
    def num(v: float) -> str:
        return '      x' if v is None or not math.isfinite(v) else f'{v:7.2f}'

    def pct(v: float) -> str:
        return '     x' if v is None or not math.isfinite(v) else f'{v:+5.0f}%'

    head = (f'{"":19s} {"unit":10s} {"generated":>9s} {"%":>6s} {"test-track":>10s} '
            f'{"%":>6s} {"on-road":>8s}')
    lines = [head, '-' * len(head)]
    for _, r in table.iterrows():
        lines.append(f'{ROW_NAMES.get(r["axis"], r["axis"]):19s} {r["unit"]:10s} '
                     f'{num(r["generated"]):>9s} {pct(r["generated_pct"]):>6s} '
                     f'{num(r["test-track"]):>10s} {pct(r["test-track_pct"]):>6s} '
                     f'{num(r["on-road"]):>8s}')
    lines.append('% = 100 (case - on-road) / on-road; x = not in that case (the plan has no '
                 'vertical, roll or pitch motion)')
    return '\n'.join(lines)


def path_figure(run: Path, plan: Path, out: Path, track=(175.0, 70.0)) -> Path:
    """Draw the plan and the driven path (the bridge's vehicle/state pose) on the track."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from road2track_core.area import rectangle
    from road2track_core.io import bag, mcap_io
    from road2track_core.io.plan_files import load_plan

    p = load_plan(plan)
    xs, ys, stops = [], [], []
    for topic, msg, _ in (m for f in bag.mcap_files(run) for m in mcap_io.read_messages(f)):
        if topic.endswith('vehicle/state') and msg.has_pose and math.isfinite(msg.x_m):
            xs.append(msg.x_m)
            ys.append(msg.y_m)
            if msg.speed_mps < 0.1:
                stops.append((msg.x_m, msg.y_m))
    fig, ax = plt.subplots(figsize=(10, 4.8))
    area = p.area if p.area is not None else rectangle(*track)  # the plan's own test area
    rings = area.outlines()
    for r in rings['edge']:
        ax.plot(r[:, 0], r[:, 1], 'k-', lw=2)
    for i, r in enumerate(rings['nogo']):
        ax.fill(r[:, 0], r[:, 1], facecolor='none', edgecolor='firebrick', hatch='//',
                label='no-go zone' if i == 0 else None)
    ax.plot(p.x_m, p.y_m, '--', color='tab:blue', lw=1.2, label='plan')
    ax.plot(xs, ys, '-', color='tab:orange', lw=1.5, label='driven (simulated vehicle)')
    if stops:
        sx, sy = zip(*stops, strict=True)
        ax.plot(sx, sy, 'o', color='tab:red', ms=4, label='standstill')
    ax.plot(p.x_m[0], p.y_m[0], 'k^', ms=8, label='start')
    x0, y0, x1, y1 = area.bounds
    ax.set_xlim(x0 - 5, x1 + 5)
    ax.set_ylim(y0 - 5, y1 + 5)
    ax.set_aspect('equal')
    ax.set_xlabel('X [m]')
    ax.set_ylabel('Y [m]')
    name = area.name or f'{x1 - x0:g} m x {y1 - y0:g} m area'
    ax.set_title(f'Driven path on the {name} ({p.plan_id})')
    ax.legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def run_demo(settings: DemoSettings, progress: Progress = print) -> DemoResult:
    """Run the whole demo; see the module docstring.

    The folder gets a manifest of what the demo wrote (:func:`road2track_core.io.files.
    write_manifest`), also after a failure. A folder that holds an earlier demo is replaced
    as a whole when the new run is complete: the run is written into a temporary folder
    beside it and swapped in atomically; a failed run leaves the earlier one as it was.

    :raises DemoError: a step failed (the message names the step and what went wrong).
    :raises road2track_core.io.files.FileCheckError: the folder holds files the demo did not write.
    """
    from road2track_core.io import files

    final = Path(settings.out_dir)
    with files.OutputSet() as outs:
        replacing = files.check_own_folder('-o', final, 'demo')
        out = outs.folder(final, command='demo') if replacing else final
        out.mkdir(parents=True, exist_ok=True)
        try:
            result = _run_demo_in(settings, out, progress)
        except BaseException:
            _keep_failed(out, final, replacing, progress)
            raise
        if replacing:
            result = _moved(result, out, final)
        (out / 'demo_summary.json').write_text(json.dumps(result.summary(), indent=2,
                                                          default=str) + '\n')
        if not replacing:
            files.write_manifest(out, 'demo')
    return result


def _keep_failed(out: Path, final: Path, replacing: bool, progress: Progress) -> None:
    """Mark a failed run's folder as the demo's (a rerun may replace it); keep its logs.

    A failed run that was to replace an earlier one moves to ``<DIR>.failed-<UTC time>``
    beside it (the earlier run stays in ``DIR``).
    """
    import datetime as _dt

    from road2track_core.io import files

    with contextlib.suppress(OSError):
        if replacing:
            stamp = _dt.datetime.now(_dt.UTC).strftime('%Y%m%d_%H%M%S')
            kept = final.with_name(f'{final.name}.failed-{stamp}')
            os.rename(out, kept)
            progress(f'  the failed run is kept in {kept} (its logs); {final} holds the '
                     'earlier run, as it was')
            out = kept
        files.write_manifest(out, 'demo')


def _moved(result: DemoResult, old: Path, new: Path) -> DemoResult:
    """Return ``result`` with its paths below ``old`` moved below ``new``."""
    import dataclasses

    def move(p: Any) -> Any:
        try:
            return type(p)(new / Path(p).relative_to(old))
        except ValueError:
            return p

    return dataclasses.replace(
        result, out_dir=new, onroad=move(result.onroad), plan=move(result.plan),
        run=move(result.run), figure=move(result.figure),
        files={k: move(v) for k, v in result.files.items()})


def _run_demo_in(settings: DemoSettings, out: Path, progress: Progress) -> DemoResult:
    """Run the demo's four steps with every file in ``out`` (see :func:`run_demo`)."""
    t0 = time.monotonic()
    duration = _duration(settings)
    onroad, participant = _write_onroad(settings, out, progress, duration)
    progress('[2/4] planning it onto the 175 m x 70 m track (MPC, Np = 90, Ts = 0.1 s)')
    t_plan = time.monotonic()
    cached = False
    if settings.plan is not None:
        plan = Path(settings.plan)
        progress(f'  the given plan {plan} (no planning)')
    elif settings.plan_cache is None:
        plan = plan_drive(onroad, out, duration, progress)
    else:
        plan, cached = cached_plan(onroad, out, duration, settings.plan_cache, progress)
    planning_s = time.monotonic() - t_plan
    progress('[3/4] closed-loop drive: bus, simulated vehicle, bridge, planner, MSDV monitor, '
             'MISC logger + scripted participant, recorder')
    launcher = Launcher(out / 'logs')
    try:
        drive = drive_plan(plan, out, settings, progress, launcher, participant)
    except LaunchError as e:
        raise DemoError(f'a node failed: {e}') from e
    drive.update(planning_s=planning_s, plan_cached=cached)
    run = out / RUN_NAME
    if not (run / 'metadata.yaml').is_file():
        raise DemoError(f'the recorder wrote no bag {run}; see {out / "logs" / "recorder.log"}')
    progress(f'  drive: {drive["driven_s"]:.0f} s'
             + (f' simulated in {drive["driven_wall_s"]:.0f} s of wall time '
                f'({drive["speed_achieved"]:.2f}x real time)' if settings.speed is not None
                else '') + ', '
             f'{"reached the end of the plan" if drive["finished"] else drive.get("note", "")}')
    timing = drive.get('vehicle_timing') or {}
    if timing.get('lost_s', 0.0) > 0:
        progress(f'  warning: the host stalled the simulated vehicle for longer than it can '
                 f'catch up ({timing["lost_s"]:.1f} s lost, the longest stall '
                 f'{timing["max_late_ms"]:.0f} ms): the drive is stretched in time and its MSDV '
                 f'is not the plan\'s; --speed runs it on simulated time, where stalls do not '
                 f'count')
    progress('[4/4] MSDV table and path figure')
    result = _compare(onroad, run, plan, out, participant, drive)
    result.drive['total_s'] = time.monotonic() - t0
    return result


def _duration(settings: DemoSettings) -> float | None:
    """Return the length of the drive to recreate [s]; None: the whole drive."""
    if settings.duration_s is not None:
        return settings.duration_s
    if settings.plan is not None:
        from road2track_core.errors import PlanError
        from road2track_core.io.plan_files import load_plan

        try:
            return load_plan(settings.plan).duration_s
        except PlanError as e:
            raise InputError(f'--plan: {e}') from e
    return None if settings.drive is not None else DEFAULT_DURATION_S


def plan_reference_file(plan: Path) -> Path:
    """Return the on-road drive a plan was made from, found beside the plan file.

    :raises DemoError: the plan names several references or none, or it is not there.
    """
    import json as _json

    from road2track_core.io.plan_files import read_plan_metadata

    try:
        refs = _json.loads(read_plan_metadata(plan).get('references', '[]'))
    except ValueError:
        refs = []
    if len(refs) != 1:
        raise InputError(f'--plan {plan}: the plan names {len(refs)} references '
                        f'({", ".join(refs) or "none"}); pass the on-road drive with --drive')
    found = Path(plan).parent / Path(refs[0]).name
    if not found.exists():
        raise InputError(f'--plan {plan}: its reference {refs[0]} is not beside it ({found}); '
                        'pass the on-road drive with --drive FILE')
    return found


def _write_onroad(settings: DemoSettings, out: Path, progress: Progress,
                  duration: float | None) -> tuple[Path, str]:
    """Write the on-road drive (step 1); return its file and the participant id."""
    progress('[1/4] on-road drive (' + ('the whole drive' if duration is None else
                                        f'{duration:.0f} s') + ')')
    src = settings.drive
    if src is None and settings.plan is not None:
        src = plan_reference_file(Path(settings.plan))
        progress(f'  the plan\'s reference: {src}')
    if src is None:
        from road2track.onroad import write_onroad_mcap

        onroad = write_onroad_mcap(out / 'onroad.mcap', duration, settings.seed)
        progress(f'  synthetic urban drive, seed {settings.seed}: {onroad}')
        return onroad, PARTICIPANT
    return _copy_onroad(Path(src), out, progress, duration)


def _copy_onroad(src: Path, out: Path, progress: Progress,
                 duration: float | None) -> tuple[Path, str]:
    """Write the first ``duration`` s (None: all) of the on-road drive ``src`` to the folder."""
    if src.resolve() == (out / 'onroad.mcap').resolve():
        return src, onroad_participant(src)  # the plan's reference is the demo's own
    if src.suffix.lower() == '.csv':
        from mpc_planner_node.reference import ReferenceDataError, read_reference
        from road2track.onroad import write_csv_onroad

        try:
            duration = read_reference(src).duration_s if duration is None else duration
            onroad = write_csv_onroad(src, out / 'onroad.mcap', duration)
        except ReferenceDataError as e:
            raise DemoError(f'--drive: {e} (expected the planner\'s CSV: t, ax, ay[, v, '
                            f'yaw_rate] in s, m/s^2, m/s, rad/s)') from e
        progress(f'  first {duration:.0f} s of {src} (CSV, participant '
                 f'{PARTICIPANT}): {onroad}')
        return onroad, PARTICIPANT
    from road2track_core.io.bag import BagError
    from road2track_core.io.mcap_io import McapReadError

    try:
        participant = onroad_participant(src)
        duration = _recording_span_s(src) if duration is None else duration
        onroad = trim_recording(src, out / 'onroad.mcap', duration, participant)
    except (McapReadError, BagError) as e:
        raise DemoError(f'--drive: {e}; expected an on-road recording (MCAP or bag folder '
                        f'with vehicle/state) or a CSV (t, ax, ay[, v, yaw_rate])') from e
    progress(f'  first {duration:.0f} s of {src} (participant '
             f'{participant}): {onroad}')
    return onroad, participant


def _recording_span_s(src: Path) -> float:
    """Return the time a recording spans [s] (its files' first to last message)."""
    from road2track_core.io import bag, mcap_io

    spans = [mcap_io.time_span_ns(f) for f in bag.mcap_files(src)]
    spans = [sp for sp in spans if sp is not None]
    if not spans:
        raise DemoError(f'--drive {src}: an empty recording')
    return (max(b for _, b in spans) - min(a for a, _ in spans)) * 1e-9


def _compare(onroad: Path, run: Path, plan: Path, out: Path, participant: str,
             drive: dict[str, Any]) -> DemoResult:
    """Step 4: the MSDV table and the path figure of the run."""
    table, text, notes = msdv_table(onroad, run, plan, participant)
    figure = path_figure(run, plan, out / 'path.png')
    result = DemoResult(out_dir=out, onroad=onroad, plan=plan, run=run, figure=figure,
                        table=table, table_text=text, drive=drive, notes=notes,
                        participant=participant)
    result.files = {'onroad': str(onroad), 'plan': str(plan), 'plan_report':
                    str(out / 'plan_report.json'), 'plan_figure': str(out / 'plan.png'),
                    'run': str(run), 'path_figure': str(figure), 'logs': str(out / 'logs'),
                    'misc': str(out / 'misc')}
    return result


def default_out_dir() -> Path:
    """Return ``road2track_demo/<UTC time>`` below the working directory."""
    import datetime as _dt

    return Path('road2track_demo') / _dt.datetime.now(_dt.UTC).strftime('%Y%m%d_%H%M%S')


def _env_ok() -> str | None:
    """Return why the demo cannot run here, or None."""
    if not os.environ.get('AMENT_PREFIX_PATH'):
        return 'AMENT_PREFIX_PATH is not set: run scripts/setup.sh or source the ROS install'
    return None
