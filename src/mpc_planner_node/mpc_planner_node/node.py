"""ROS 2 node of the planner: loads a plan file, publishes it, streams the target point.

* ``plan`` (road2track_interfaces/Plan, transient local): the whole plan, once at start-up, so
  late joiners (the CAN bridge, the recorder) get it.
* ``plan/path`` (nav_msgs/Path, transient local): the plan as poses in frame ``track`` for
  visualisation (every ``path.decimation``-th point).
* ``planner/start`` (std_srvs/Trigger): start streaming ``plan/target`` (PlanTarget) from the
  first point at ``rate_hz``; the index follows the elapsed time (``index = floor(elapsed /
  ts_s)``), so a late timer skips points instead of falling behind.  Refused while running.
* ``planner/stop`` (Trigger) and ``abort`` (road2track_interfaces/Abort): stop streaming.
* ``/diagnostics``: state (idle / running / finished / stopped / aborted), plan id, SHA-256,
  index, the reason of the last stop.

The plan file is checked when loaded (its SHA-256 must match the points, and
``expected_sha256`` if given); a bad file is a configuration error (exit status 2).
"""

from __future__ import annotations

import math

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from std_srvs.srv import Trigger

from mpc_planner_node.errors import ConfigError
from road2track_core import AbortSource, Level, Param, TrackPlan
from road2track_core.io import load_plan
from road2track_interfaces.msg import Abort, Plan, PlanPoint, PlanTarget
from road2track_ros import check_ranges, declare_all, names, qos
from road2track_ros.clock import ProgressReporter, node_seconds, uses_sim_time
from road2track_ros.diagnostics import Diagnostics
from road2track_ros.node_main import run_node
from road2track_ros.stamps import to_stamp

FRAME = 'track'

PARAMS = [
    Param('plan_file', '', 'Plan to publish: an MCAP or CSV written by "road2track plan".',
          read_only=True),
    Param('expected_sha256', '', 'If set, refuse a plan whose SHA-256 differs (hex).',
          read_only=True),
    Param('rate_hz', 0.0, 'Rate of plan/target [Hz]; 0 = the plan\'s own rate (1 / ts_s).',
          read_only=True, min_value=0.0, max_value=1000.0),
    Param('path.decimation', 1, 'Publish every n-th plan point in plan/path.', read_only=True,
          min_value=1, max_value=1000),
    Param('diagnostics.period_s', 1.0, 'Period of the /diagnostics status [s].',
          read_only=True, min_value=0.1, max_value=60.0),
]

def plan_message(plan: TrackPlan, stamp) -> Plan:
    """Return the ``Plan`` message of ``plan``."""
    msg = Plan()
    msg.header.stamp = stamp
    msg.header.frame_id = FRAME
    msg.plan_id = plan.plan_id
    msg.sha256 = plan.sha256
    msg.area_sha256 = plan.area_sha256  # '': the paper's rectangle
    msg.ts_s = plan.ts_s
    msg.points = [PlanPoint(**plan.point(i)) for i in range(len(plan))]
    return msg


def path_message(plan: TrackPlan, stamp, decimation: int = 1) -> Path:
    """Return the plan as a ``nav_msgs/Path`` (heading as a yaw quaternion)."""
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = FRAME
    idx = list(range(0, len(plan), decimation))
    if idx[-1] != len(plan) - 1:
        idx.append(len(plan) - 1)
    for i in idx:
        p = PoseStamped()
        p.header.frame_id = FRAME
        p.header.stamp = to_stamp(float(plan.t_s[i]))
        p.pose.position.x = float(plan.x_m[i])
        p.pose.position.y = float(plan.y_m[i])
        half = float(plan.psi_rad[i]) / 2
        p.pose.orientation.z = math.sin(half)
        p.pose.orientation.w = math.cos(half)
        msg.poses.append(p)
    return msg


class MpcPlannerNode(Node):
    """Publishes a plan and streams its target point (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__('mpc_planner')
        self._params = {p.name: p for p in PARAMS}
        v = declare_all(self, PARAMS)
        self.add_on_set_parameters_callback(lambda ch: check_ranges(self._params, ch))
        if not v['plan_file']:
            raise ConfigError('parameter plan_file: expected the path of a plan (MCAP or CSV), '
                              'got nothing')
        try:
            self.plan = load_plan(v['plan_file'])
        except ValueError as e:  # a malformed plan file (the plan library's error)
            raise ConfigError(f'parameter plan_file: {e}') from e
        want = str(v['expected_sha256']).strip().lower()
        if want and want != self.plan.sha256:
            raise ConfigError(f'plan {v["plan_file"]}: SHA-256 {self.plan.sha256} differs from '
                              f'expected_sha256 {want}')
        rate = float(v['rate_hz']) or 1.0 / self.plan.ts_s
        self._period = 1.0 / rate
        self._state = 'idle'
        self._reason = ''
        self._t_start = 0.0
        self._index = -1
        self._published = 0
        now = self.get_clock().now().to_msg()
        self._pub_plan = self.create_publisher(Plan, names.PLAN, qos.LATCHED)
        self._pub_path = self.create_publisher(Path, names.PLAN_PATH, qos.LATCHED)
        self._pub_target = self.create_publisher(PlanTarget, names.PLAN_TARGET, qos.STREAM)
        self._diag = Diagnostics(self, 'mpc_planner', hardware_id='planner')
        self._plan_msg = plan_message(self.plan, now)
        self._pub_plan.publish(self._plan_msg)
        self._pub_path.publish(path_message(self.plan, now, int(v['path.decimation'])))
        self.create_service(Trigger, names.PLANNER_START, self._on_start)
        self.create_service(Trigger, names.PLANNER_STOP, self._on_stop)
        self.create_subscription(Abort, names.ABORT, self._on_abort, qos.EVENTS)
        # simulated time: report each target cycle, so the clock does not outrun the targets
        self._progress = ProgressReporter(self) if uses_sim_time(self) else None
        self._timer = self.create_timer(self._period, self._on_timer)
        self.create_timer(v['diagnostics.period_s'], self._publish_diagnostics)
        self._startup_wall = node_seconds(self)
        self.get_logger().info(
            f'plan {self.plan.plan_id}: {len(self.plan)} points, {self.plan.duration_s:.1f} s, '
            f'sha256 {self.plan.sha256[:16]}...; target at {rate:g} Hz on planner/start')

    # --- services and events -------------------------------------------------------------

    def _on_start(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        if self._state == 'running':
            response.success = False
            response.message = f'already running (point {self._index} of {len(self.plan)})'
            return response
        self._state = 'running'
        self._reason = ''
        self._t_start = node_seconds(self)
        self._index = -1
        self._on_timer()
        response.success = True
        response.message = f'streaming plan {self.plan.plan_id} from point 0'
        self.get_logger().info(response.message)
        return response

    def _stop(self, state: str, reason: str) -> None:
        if self._state != 'running':
            return
        self._state = state
        self._reason = reason
        self.get_logger().warning(f'target stream {state} at point {self._index}: {reason}')
        self._publish_diagnostics()

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        was = self._state
        self._stop('stopped', 'planner/stop')
        response.success = was == 'running'
        response.message = ('stopped' if response.success else f'not running ({was})')
        return response

    def _on_abort(self, msg: Abort) -> None:
        src = AbortSource.label_of(msg.source)
        self._stop('aborted', f'abort from {src}: {msg.reason}')

    # --- streaming -----------------------------------------------------------------------

    def _on_timer(self) -> None:
        if self._progress is not None:
            self._progress.report(self.get_clock().now().nanoseconds)
        if self._state != 'running':
            return
        n = len(self.plan)
        elapsed = node_seconds(self) - self._t_start
        index = min(int(elapsed / self.plan.ts_s + 1e-9), n - 1)
        self._index = index
        msg = PlanTarget()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = FRAME
        msg.plan_id = self.plan.plan_id
        msg.index = index
        msg.point = self._plan_msg.points[index]
        self._pub_target.publish(msg)
        self._published += 1
        if index >= n - 1:
            self._state = 'finished'
            self._reason = 'end of plan'
            self.get_logger().info(f'plan {self.plan.plan_id} finished')

    def _publish_diagnostics(self) -> None:
        level = Level.WARN if self._state == 'aborted' else Level.OK
        self._diag.publish(self._diag.status(
            'plan', level, self._state + (f': {self._reason}' if self._reason else ''), {
                'plan_id': self.plan.plan_id, 'sha256': self.plan.sha256,
                'n_points': len(self.plan), 'ts_s': self.plan.ts_s, 'index': self._index,
                'targets_published': self._published, 'state': self._state}))


def main(args: list[str] | None = None) -> int:
    """Run the planner node (``mpc_planner_node --ros-args -p plan_file:=plan.mcap``)."""
    return run_node(MpcPlannerNode, args, node_name='mpc_planner')


if __name__ == '__main__':
    raise SystemExit(main())
