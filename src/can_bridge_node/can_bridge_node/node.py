"""The CAN bridge node (managed): parameters in, topics out; logic in ``bridge.BridgeCore``."""

from __future__ import annotations

import math
import sys

from nav_msgs.msg import Odometry
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle.publisher import LifecyclePublisher
from sensor_msgs.msg import Imu
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from can_bridge_node.bridge import (
    STREAM_PARAMS,
    SUPERVISION_PARAMS,
    BridgeCore,
    BridgeSettings,
    StreamSettings,
)
from can_bridge_node.decoder import DecodedState, KeypadEvent
from can_bridge_node.errors import ConfigError
from can_bridge_node.misc_watch import REQUIRE_PARAM as REQUIRE_MISC
from can_bridge_node.motion import (
    BODY_FRAME,
    NOISE_PARAMS,
    TRACK_FRAME,
    SensorNoise,
    imu_fields,
    odometry_fields,
)
from can_bridge_node.plan import (
    area_sha256_of_msg,
    load_expected_plan,
    normalize_sha256,
    plan_from_msg,
)
from can_bridge_node.safety import AREA_PARAMS, SAFETY_PARAMS, SafetyLimits, configured_area
from can_bridge_node.simtime import SimTimeDriver, check_sim_time_bus
from road2track_core import EventLevel, Level, Param, Status, settings_kwargs
from road2track_core.can import BITRATE_PARAM, DEFAULT_REMOTE_URL, BusSettings, CanConfigError
from road2track_interfaces.msg import (
    Abort,
    CanFrame,
    MiscRating,
    Plan,
    PlanTarget,
    SessionInfo,
    VehicleState,
)
from road2track_ros import check_ranges, declare_all, names, qos
from road2track_ros.clock import (
    SIM_PROGRESS,
    ProgressReporter,
    parse_progress,
    to_ns,
    uses_sim_time,
)
from road2track_ros.diagnostics import Diagnostics
from road2track_ros.node_main import run_node
from road2track_ros.stamps import to_stamp

REARM = names.BRIDGE_REARM      # std_srvs/Trigger: clear a latched stop (operator)
STOP = names.BRIDGE_STOP        # std_srvs/Trigger: latch an operator stop

RO = True
#: The ``bus.*`` parameters, one row per :class:`BusSettings` field; BusSettings checks the
#: values (the bit-rate row is the transport's ``BITRATE_PARAM``).
BUS_PARAMS = (
    Param('bus.interface', 'remote', 'CAN backend: socketcan (can0 on the car, vcan0 in tests), '
          'virtual, or remote (python-can-remote server on loopback)', RO, field='interface'),
    Param('bus.channel', 'vcan0', 'SocketCAN / virtual channel name (unused for remote)', RO,
          field='channel'),
    BITRATE_PARAM,  # road2track_core.can.transport: BusSettings checks it
    Param('bus.fd', False, 'use CAN FD frames', RO, field='fd'),
    Param('bus.remote_url', DEFAULT_REMOTE_URL, 'python-can-remote server URL (bus.interface '
          'remote); start the server with: road2track can serve', RO, field='remote_url'),
)
PARAMS = [
    *BUS_PARAMS,  # declared here, checked by BusSettings
    Param('mapping.file', 'mapping_road2track.yaml', 'YAML mapping from DBC signals to the '
          'vehicle state: a bundled name (mapping_road2track.yaml, mapping_vw_mqb.yaml) or a '
          'path', RO),
    Param('mapping.dbc', '', "DBC overriding the mapping's dbc entry (path, bundled name or "
          "opendbc:NAME.dbc); empty: the mapping's", RO),
    Param('plan.expected_sha256', '', 'SHA-256 (64 hex digits) of the only plan the bridge '
          'streams; any other plan on the plan topic is rejected and reported', RO),
    Param('plan.expected_file', '', 'plan file (MCAP or CSV) whose SHA-256 is the expected one '
          '(alternative to plan.expected_sha256)', RO),
    Param('plan.allow_unverified', False, 'with no expected plan, stream any self-consistent '
          'plan (simulation and demo only; never on the test vehicle)', RO),
    *STREAM_PARAMS,  # declared, checked by StreamSettings and mapped from one row each
    *SAFETY_PARAMS,  # declared here, checked by SafetyLimits
    *AREA_PARAMS,  # safety.area_file, safety.area_frame: the test area (configured_area)
    Param('engage.require_planner_target', True, 'engage only while the planner publishes '
          'plan/target (planner/start); its silence after engaging stops the vehicle', RO),
    REQUIRE_MISC,  # engage.require_misc_logger: can_bridge_node.misc_watch
    *SUPERVISION_PARAMS,  # engage.*, supervision.*, safety.pose_tolerance_m: BridgeSettings
    Param('publish.frames', True, 'publish every received / sent frame on can/rx, can/tx', RO),
    Param('publish.odometry_imu', True, 'also publish every state as vehicle/odometry '
          '(nav_msgs/Odometry, where the bus reports a pose) and vehicle/imu (sensor_msgs/Imu)',
          RO),
    *NOISE_PARAMS,  # noise.*: the covariances of vehicle/odometry and vehicle/imu
    Param('publish.diagnostics_rate_hz', 1.0, 'periodic /diagnostics rate [Hz] (faults are '
          'also published at once)', RO, 0.1, 50.0),
]


#: Not a bridge setting: how the node starts (see :class:`CanBridgeNode`).
AUTOSTART = Param('lifecycle.autostart', True, 'configure and activate at start (false: wait '
                  'for ros2 lifecycle set /can_bridge_node configure, then activate)', RO)
#: Simulated time (use_sim_time): see :mod:`can_bridge_node.simtime`.
CLOCK_PARAMS = [
    Param('clock.allow_sim_time_on_socketcan', False, 'accept use_sim_time on a SocketCAN '
          'interface that is not a virtual vcan (never on the test vehicle)', RO),
    Param('clock.lockstep_after', 'vehicle_sim_node', 'use_sim_time: the sim/progress '
          'participant after whose step the bridge steps (the simulated vehicle)', RO),
]


def settings_from_params(v: dict) -> BridgeSettings:
    """Map the declared parameter values onto :class:`BridgeSettings`.

    The test area is ``safety.area_file``, else the area recorded in ``plan.expected_file``,
    else the ``safety.x/y`` box (:func:`can_bridge_node.safety.configured_area`).

    :raises ConfigError: inconsistent values (e.g. both expected hash and file, and they differ;
        an area file and the expected plan's area differ).
    """
    expected = normalize_sha256(v['plan.expected_sha256'], 'plan.expected_sha256')
    plan_area = None
    if v['plan.expected_file']:
        expected_plan = load_expected_plan(v['plan.expected_file'])
        from_file = expected_plan.sha256
        if expected and expected != from_file:
            raise ConfigError(f'plan.expected_sha256 {expected[:12]}... and plan.expected_file '
                              f'({from_file[:12]}...) name different plans')
        expected, plan_area = from_file, expected_plan.area
    area = configured_area(v['safety.area_file'], v['safety.area_frame'], plan_area,
                           v['plan.expected_file'])
    return BridgeSettings(
        bus=BusSettings(**settings_kwargs(BUS_PARAMS, v)),
        mapping=v['mapping.file'], dbc=v['mapping.dbc'],
        stream=StreamSettings(**settings_kwargs(STREAM_PARAMS, v)),
        safety=SafetyLimits(**settings_kwargs(SAFETY_PARAMS, v), area=area),
        expected_sha256=expected, allow_unverified_plan=v['plan.allow_unverified'],
        require_planner_target=v['engage.require_planner_target'],
        require_misc_logger=v['engage.require_misc_logger'],
        **settings_kwargs(SUPERVISION_PARAMS, v))


class CanBridgeNode(LifecycleNode):
    """Bridge between the suite's topics and the CAN bus (see the package README).

    A managed (lifecycle) node, as autowarefoundation/ros2_socketcan's nodes are:

    - **configure**: read and check the parameters, load the mapping and DBC, hash the
      expected plan file, open the bus (the receive thread starts and supervises it);
    - **activate**: publish vehicle states and frames, and stream the plan (path window,
      command and heartbeat frames); the vehicle can be engaged from here only;
    - **deactivate**: latch a stop request and send it on the bus at once, then stop
      streaming (the operator's ``can_bridge/rearm`` clears the stop, as after any stop);
    - **cleanup** / **shutdown**: close the bus (a shutdown from active sends the stop first).

    ``lifecycle.autostart`` (default true) configures and activates the node at start, so
    ``ros2 run`` and the suite's launcher get a streaming bridge; with false it waits for
    ``ros2 lifecycle set /can_bridge_node configure`` / ``activate``. The operator services
    ``can_bridge/stop`` and ``can_bridge/rearm`` exist in every state.
    """

    def __init__(self) -> None:
        super().__init__('can_bridge_node')
        v = declare_all(self, PARAMS + [AUTOSTART] + CLOCK_PARAMS)
        self.add_on_set_parameters_callback(
            lambda changes: check_ranges({p.name: p for p in PARAMS}, changes))
        self.settings = settings_from_params(v)  # a bad value: exit 2 before anything opens
        self._sim_time = uses_sim_time(self)
        if self._sim_time:
            check_sim_time_bus(self.settings.bus, v['clock.allow_sim_time_on_socketcan'])
        self._lockstep_after = v['clock.lockstep_after']
        self._sim: SimTimeDriver | None = None
        self._progress = ProgressReporter(self) if self._sim_time else None
        self._publish_frames = v['publish.frames']
        self._noise = SensorNoise(**settings_kwargs(NOISE_PARAMS, v))
        self._publish_motion = v['publish.odometry_imu']
        self._pub_odom = self._pub_imu = None
        self.core: BridgeCore | None = None
        self._config_error: Exception | None = None
        self._session = SessionInfo()
        self._entities: list = []
        self._streaming = False
        self._pub_abort = self.create_publisher(Abort, names.ABORT, qos.EVENTS)
        self._diagnostics = Diagnostics(self, 'can_bridge',
                                        hardware_id=self.settings.bus.describe())
        self.create_service(Trigger, REARM, self._srv_rearm)
        self.create_service(Trigger, STOP, self._srv_stop)
        self.create_timer(1.0 / v['publish.diagnostics_rate_hz'], self.publish_diagnostics)
        # faults and state changes are published at once: the receive thread triggers this
        # guard condition (no polling timer waking the executor at the bus rate)
        self._diag_now = self.create_guard_condition(self.publish_diagnostics)
        if v['lifecycle.autostart']:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise self._config_error or ConfigError('configure failed')
            if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
                raise ConfigError('activate failed; see the log')

    # -- lifecycle transitions ----------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load the parameters, mapping and expected plan; open the bus."""
        try:
            self.settings = settings_from_params(
                {p.name: self.get_parameter(p.name).value for p in PARAMS})
            s = self.settings
            self._frame_id = s.bus.channel if s.bus.interface != 'remote' else 'remote'
            pubs = {t: self.create_lifecycle_publisher(m, n, q) for t, m, n, q in (
                ('state', VehicleState, names.VEHICLE_STATE, qos.STREAM),
                ('rx', CanFrame, names.CAN_RX, qos.STREAM),
                ('tx', CanFrame, names.CAN_TX, qos.STREAM),
                ('keypad', MiscRating, names.MISC_KEYPAD, qos.EVENTS))}
            self._entities = list(pubs.values())
            self._pub_state, self._pub_rx = pubs['state'], pubs['rx']
            self._pub_tx, self._pub_keypad = pubs['tx'], pubs['keypad']
            if self._publish_motion:
                self._pub_odom, self._pub_imu = self._motion_publishers()
            self.core = BridgeCore(
                s, on_state=self._on_state, on_keypad=self._on_keypad,
                on_frame=self._on_frame if self._publish_frames else None,
                on_event=self._on_event, on_stop=self._on_stop)
        except (ValueError, OSError, KeyError) as e:
            self._config_error = e
            self.get_logger().error(f'configure failed: {e}')
            self._drop_entities()
            return TransitionCallbackReturn.FAILURE
        self._entities += self._create_subscriptions()
        if self._sim_time:  # lock-step behind the simulated vehicle, no receive thread
            self._sim = SimTimeDriver(self.core, self._progress.report, self._lockstep_after)
            try:
                self._sim.attach()
            except (ValueError, OSError) as e:
                self._config_error = e
                self.get_logger().error(f'configure failed: {e}')
                self._close_core()
                return TransitionCallbackReturn.FAILURE
            self._entities.append(self.create_subscription(
                Header, SIM_PROGRESS,
                lambda m: self._sim.on_progress(*parse_progress(m.frame_id), to_ns(m.stamp)),
                qos.STREAM))
        else:
            self.core.start()
        self.get_logger().info(
            f'configured: CAN bridge on {s.bus.describe()}, mapping {self.core.mapping.source}, '
            f'expected plan {s.expected_sha256[:12] or "(none)"}, test area '
            f'{s.safety.guarded.describe()}')
        self._diag_now.trigger()
        return super().on_configure(state)

    def _motion_publishers(self) -> tuple[LifecyclePublisher, LifecyclePublisher]:
        """The standard motion messages' publishers (vehicle/odometry, vehicle/imu)."""
        odom = self.create_lifecycle_publisher(Odometry, names.VEHICLE_ODOMETRY, qos.STREAM)
        imu = self.create_lifecycle_publisher(Imu, names.VEHICLE_IMU, qos.STREAM)
        self._entities += [odom, imu]
        return odom, imu

    def _create_subscriptions(self) -> list:
        """The inputs of a configured bridge: plan, target, abort, session, MISC heartbeat."""
        return [
            self.create_subscription(Plan, names.PLAN, self._on_plan, qos.LATCHED),
            self.create_subscription(PlanTarget, names.PLAN_TARGET, self._on_target,
                                     qos.STREAM),
            self.create_subscription(Abort, names.ABORT, self._on_abort, qos.EVENTS),
            self.create_subscription(SessionInfo, names.SESSION, self._on_session, qos.LATCHED),
            self.create_subscription(SessionInfo, names.MISC_HEARTBEAT, self._on_misc_heartbeat,
                                     qos.STATUS)]

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Publish and stream (from the core's receive thread, or in lock-step)."""
        self._streaming = True
        if self._sim is not None:
            self._sim.active = True
        else:
            self.core.stream(True)
        self.get_logger().info('active: streaming')
        self._diag_now.trigger()
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Send the stop request, then stop streaming."""
        self._stop_streaming('lifecycle deactivate')
        self.get_logger().info('inactive: stop request sent, streaming stopped')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Close the bus and forget the configuration."""
        self._close_core()
        self.get_logger().info('unconfigured: bus closed')
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop (when active) and close the bus."""
        if self._streaming:
            self._stop_streaming('lifecycle shutdown')
        self._close_core()
        self.get_logger().info('finalized: bus closed')
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Close the bus after a failed transition (back to unconfigured)."""
        self._close_core()
        return TransitionCallbackReturn.SUCCESS

    def _now(self) -> float | None:
        """The core's time: None (its monotonic clock), or the simulated step's."""
        return None if self._sim is None else self._sim.now_s

    def _stop_streaming(self, why: str) -> None:
        if self._sim is not None:
            self._sim.active = False
        if self.core is not None:
            self.core.request_stop(why)
            self.core.tick(self._now())  # the stop request goes on the bus now
            self.core.stream(False)
        self._streaming = False
        self._diag_now.trigger()

    def _close_core(self) -> None:
        self._streaming = False
        if self.core is not None:
            self.core.close()
            self.core = None
        self._sim = None
        self._drop_entities()
        self._diag_now.trigger()

    def _drop_entities(self) -> None:
        self._pub_odom = self._pub_imu = None
        for e in self._entities:
            if isinstance(e, LifecyclePublisher):
                self.destroy_lifecycle_publisher(e)
            else:
                self.destroy_subscription(e)
        self._entities = []

    def lifecycle_state(self) -> str:
        """Return the label of the current lifecycle state (``active``, ...)."""
        return self._state_machine.current_state[1]

    # -- bus -> topics ------------------------------------------------------------------------
    def _on_state(self, st: DecodedState) -> None:
        m = VehicleState()
        m.header.stamp = to_stamp(st.stamp_s)  # simulated time: SimTimeDriver's stamps
        # the pose's frame where there is one (body quantities are always base_link, REP 103)
        m.header.frame_id = TRACK_FRAME if st.has_pose else BODY_FRAME
        for k, val in st.values.items():
            setattr(m, k, float(val))
        m.has_pose = st.has_pose
        if not st.has_pose:
            m.x_m = m.y_m = m.heading_rad = math.nan
        m.sequence = st.sequence % 2**32
        self._pub_state.publish(m)
        if self._pub_imu is not None:
            self._publish_motion_msgs(st, m.header.stamp)

    def _publish_motion_msgs(self, st: DecodedState, stamp) -> None:
        """Publish ``st`` as sensor_msgs/Imu and (with a pose) nav_msgs/Odometry."""
        f = imu_fields(st.values, self._noise)
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = stamp, BODY_FRAME
        a, w = imu.linear_acceleration, imu.angular_velocity
        a.x, a.y, a.z = f['linear_acceleration']
        w.x, w.y, w.z = f['angular_velocity']
        imu.linear_acceleration_covariance = f['linear_acceleration_covariance']
        imu.angular_velocity_covariance = f['angular_velocity_covariance']
        imu.orientation_covariance = f['orientation_covariance']
        self._pub_imu.publish(imu)
        if not st.has_pose:
            return
        f = odometry_fields(st.values, self._noise)
        odom = Odometry(child_frame_id=BODY_FRAME)
        odom.header.stamp, odom.header.frame_id = stamp, TRACK_FRAME
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        p.x, p.y, p.z = f['position']
        q.x, q.y, q.z, q.w = f['orientation']
        odom.pose.covariance = f['pose_covariance']
        lin, ang = odom.twist.twist.linear, odom.twist.twist.angular
        lin.x, lin.y, lin.z = f['linear']
        ang.x, ang.y, ang.z = f['angular']
        odom.twist.covariance = f['twist_covariance']
        self._pub_odom.publish(odom)

    def _on_keypad(self, ev: KeypadEvent) -> None:
        m = MiscRating(value=ev.value, source=MiscRating.SOURCE_KEYPAD, session=self._session)
        m.header.stamp = to_stamp(ev.stamp_s)
        m.header.frame_id = 'keypad'
        self._pub_keypad.publish(m)

    def _on_frame(self, msg, is_rx: bool) -> None:
        f = CanFrame(id=msg.arbitration_id, is_extended_id=msg.is_extended_id, is_fd=msg.is_fd,
                     is_error_frame=msg.is_error_frame, is_remote_frame=msg.is_remote_frame,
                     is_rx=is_rx, dlc=msg.dlc, data=bytes(msg.data))
        f.header.stamp = to_stamp(msg.timestamp if self._sim is None else self._sim.now_s)
        f.header.frame_id = self._frame_id
        (self._pub_rx if is_rx else self._pub_tx).publish(f)

    def _on_event(self, level: EventLevel, text: str) -> None:
        # one call site per severity: rclpy refuses a severity change at the same call site
        log = self.get_logger()
        if level == EventLevel.ERROR:
            log.error(text)
        elif level == EventLevel.WARNING:
            log.warning(text)
        else:
            log.info(text)
        self._diag_now.trigger()

    def _on_stop(self, reason: str, text: str) -> None:
        source = Abort.SOURCE_OPERATOR if reason == 'operator' else Abort.SOURCE_BRIDGE
        a = Abort(source=source, reason=f'{reason}: {text}', session=self._session)
        a.header.stamp = self.get_clock().now().to_msg()
        self._pub_abort.publish(a)

    # -- topics -> bus ------------------------------------------------------------------------
    def _on_plan(self, msg: Plan) -> None:
        if self.core is None:
            return
        try:
            plan = plan_from_msg(msg)
            area = area_sha256_of_msg(msg)
        except ConfigError as e:
            self.core.reject_plan(str(e))
            return
        self.core.offer_plan(plan, area)

    def _on_target(self, msg: PlanTarget) -> None:
        if self.core is None:
            return
        plan = self.core.plan
        if plan is not None and msg.plan_id == plan.plan_id:
            self.core.on_target(msg.index, self._now())

    def _on_abort(self, msg: Abort) -> None:
        if self.core is not None:
            self.core.on_abort(f'abort from source {msg.source}: {msg.reason}')

    def _on_misc_heartbeat(self, msg: SessionInfo) -> None:
        if self.core is not None:
            self.core.on_misc_heartbeat(msg.run_id, msg.state)

    def _on_session(self, msg: SessionInfo) -> None:
        self._session = msg

    def _srv_rearm(self, _req, resp):
        if self.core is None:
            resp.success, resp.message = False, f'not configured ({self.lifecycle_state()})'
            return resp
        resp.message = self.core.rearm()
        resp.success = True
        return resp

    def _srv_stop(self, _req, resp):
        if self.core is None:  # nothing is open, nothing streams: the vehicle is not engaged
            resp.success = False
            resp.message = (f'not configured ({self.lifecycle_state()}): no bus open, '
                            'nothing streams')
            return resp
        self.core.request_stop('operator stop service')
        if not self._streaming:  # inactive: send the stop request now all the same
            self.core.tick(self._now())
        resp.success, resp.message = True, 'stop requested'
        return resp

    # -- diagnostics --------------------------------------------------------------------------
    def publish_diagnostics(self) -> None:
        """Publish the core's statuses on /diagnostics."""
        state = self.lifecycle_state()
        d = self._diagnostics
        statuses = [d.status('lifecycle', Level.OK if state == 'active' else Level.WARN, state,
                             {'state': state})]
        for s in self.core.diagnostics() if self.core is not None else ():
            statuses.append(Status(s.name, s.level, s.message, s.values,
                                   self.core.settings.bus.describe()))
        d.publish(*statuses)

    def close(self) -> None:
        """Stop the bus thread and close the bus (called by run_node on shutdown)."""
        if self.core is not None:
            self.core.close()


def main(args: list[str] | None = None) -> int:
    """Run the node (``ros2 run can_bridge_node can_bridge_node``)."""
    # The bus thread must get the GIL within well under a millisecond when a frame arrives
    # (frame-to-topic p99 < 5 ms); CPython's default switch interval is 5 ms.
    sys.setswitchinterval(0.0005)
    return run_node(CanBridgeNode, args, config_errors=(CanConfigError,),
                    node_name='can_bridge_node')


if __name__ == '__main__':
    raise SystemExit(main())
