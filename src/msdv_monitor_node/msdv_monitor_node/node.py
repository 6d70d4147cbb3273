"""ROS 2 node of the live MSDV monitor: ``vehicle/state`` in, ``msdv/state`` and diagnostics out.

The computation is :class:`motion_sickness.msdv.StreamingMsdv` (no rclpy there); this node maps
parameters to its settings once, feeds it every VehicleState (time base ``header.stamp``; a zero
stamp falls back to the receive time), publishes the running MSDV at ``publish.rate_hz`` and a
``/diagnostics`` status every ``diagnostics.period_s``, and serves ``msdv/reset`` for the start
of a run (also done automatically when ``session`` announces a new run id).
"""

from __future__ import annotations

import math
import sys

from rclpy.node import Node
from std_srvs.srv import Trigger

from motion_sickness import (
    AXES,
    INPUT_PARAMS,
    WEIGHTING_NAMES,
    MsdvConfig,
    SampleRateError,
    StreamingMsdv,
)
from motion_sickness import Error as MsError
from msdv_monitor_node.errors import ConfigError
from road2track_core import AXIS_FIELDS, Level, Param
from road2track_interfaces.msg import MsdvAxis, MsdvState, SessionInfo, VehicleState
from road2track_ros import check_ranges, declare_all, names, qos
from road2track_ros.clock import node_seconds
from road2track_ros.diagnostics import Diagnostics
from road2track_ros.node_main import run_node
from road2track_ros.stamps import from_stamp, to_stamp

#: Diagnostics: the status is ``'msdv_monitor: msdv'`` (road2track_ros.diagnostics).
COMPONENT, DIAG_TASK = 'msdv_monitor', 'msdv'

PARAMS = [
    Param('axes', ['x', 'y'], 'Axes to integrate, any of x, y, z (accelerations) and roll, '
          'pitch, yaw (rates, differentiated); the paper\'s study uses x and y.', read_only=True),
    Param('input.fs_hz', 50.0, 'Nominal rate of vehicle/state [Hz]; the weighting filters are '
          'designed for it and a different input rate is an error.', read_only=True,
          min_value=10.0, max_value=1000.0),
    *INPUT_PARAMS,  # input.gap_s, input.rate_tolerance, input.rate_window_s: MsdvConfig
    Param('input.stale_s', 2.0, 'Warn when no vehicle/state arrived for this long [s].',
          read_only=True, min_value=0.1, max_value=3600.0),
    Param('filter.initial_state', 'steady', 'Filter start: steady (as if the first sample had '
          'lasted forever; no transient from offsets) or zero.', read_only=True),
    Param('publish.rate_hz', 1.0, 'Rate of msdv/state [Hz].', read_only=True,
          min_value=0.01, max_value=100.0),
    Param('diagnostics.period_s', 1.0, 'Period of the /diagnostics status [s].',
          read_only=True, min_value=0.1, max_value=60.0),
    Param('reset_on_new_session', True, 'Reset when the session topic announces a new run '
          'id.', read_only=True),
] + [Param(f'weighting.{a}', 'wf', f'Frequency weighting of axis {a}: '
           f'{", ".join(WEIGHTING_NAMES)}.', read_only=True) for a in AXES] \
  + [Param(f'k.{a}', 1.0, f'Multiplying factor k of axis {a} in MSDV_total.', read_only=True,
           min_value=0.0, max_value=100.0) for a in AXES]


class MsdvMonitorNode(Node):
    """Running MSDV of the vehicle motion (see the module doc)."""

    def __init__(self) -> None:
        super().__init__('msdv_monitor')
        self._params = {p.name: p for p in PARAMS}
        v = declare_all(self, PARAMS)
        self.add_on_set_parameters_callback(lambda ch: check_ranges(self._params, ch))
        axes = [str(a).strip() for a in v['axes']]
        config = MsdvConfig(
            weighting={a: v[f'weighting.{a}'] for a in AXES},
            k={a: v[f'k.{a}'] for a in AXES},
            initial_state=v['filter.initial_state'],
            gap_s=v['input.gap_s'], rate_tolerance=v['input.rate_tolerance'],
            rate_window_s=v['input.rate_window_s'])
        self._stream = StreamingMsdv(v['input.fs_hz'], axes, config)
        self._fields = [AXIS_FIELDS[a] for a in self._stream.axes]
        self._nonfinite = {a: 0 for a in self._stream.axes}
        self._prev_nonfinite = dict(self._nonfinite)
        self._stale_s = float(v['input.stale_s'])
        self._reset_on_session = bool(v['reset_on_new_session'])
        self._run_id: str | None = None
        self._rate_error = ''
        self._refused_after_error = 0
        self._last_stamp = 0.0
        self._last_rx_wall: float | None = None
        self._rx_count = 0
        self._rx_seen = 0
        self._rx_window: tuple[float, int] = (node_seconds(self), 0)
        self._input_rate = 0.0
        self._prev_rejected = 0
        self._prev_restarts = 0

        self._pub_state = self.create_publisher(MsdvState, names.MSDV_STATE, qos.STATUS)
        self._diag = Diagnostics(self, COMPONENT)
        self.create_subscription(VehicleState, names.VEHICLE_STATE, self._on_vehicle_state,
                                 qos.STREAM)
        self.create_subscription(SessionInfo, names.SESSION, self._on_session, qos.LATCHED)
        self.create_service(Trigger, names.MSDV_RESET, self._on_reset)
        self.create_timer(1.0 / v['publish.rate_hz'], self._publish_state)
        self.create_timer(v['diagnostics.period_s'], self._publish_diagnostics)
        self.get_logger().info(
            f'MSDV of {", ".join(self._stream.axes)} at {self._stream.fs_hz:g} Hz '
            f'({", ".join(f"{a}: {config.weighting[a]}, k={config.k[a]:g}" for a in axes)})')

    # --- input ---------------------------------------------------------------------------

    def _on_vehicle_state(self, msg: VehicleState) -> None:
        self._rx_count += 1  # its time is taken by the diagnostics (node clock, cheap here)
        t = from_stamp(msg.header.stamp)
        if t <= 0.0:
            t = node_seconds(self)
        if self._rate_error:
            self._refused_after_error += 1
            return
        values = [getattr(msg, f) for f in self._fields]
        for axis, v in zip(self._stream.axes, values, strict=True):
            if not math.isfinite(v):
                self._nonfinite[axis] += 1
        try:
            if self._stream.push(t, values):
                self._last_stamp = t
        except SampleRateError as e:
            self._rate_error = str(e)
            self._refused_after_error += 1
            self.get_logger().error(f'{e}; MSDV integration stopped until msdv/reset')
            self._publish_diagnostics()

    def _on_session(self, msg: SessionInfo) -> None:
        if not self._reset_on_session or not msg.run_id:
            return
        if self._run_id is not None and msg.run_id != self._run_id:
            self._reset(f'new run {msg.run_id}')
        self._run_id = msg.run_id

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        before = self._stream.result()
        self._reset('msdv/reset')
        response.success = True
        response.message = (f'MSDV reset (was MSDV_total {before.msdv_total:.4g} over '
                            f'{before.duration_s:.1f} s)')
        return response

    def _reset(self, why: str) -> None:
        self._stream.reset()
        self._rate_error = ''
        self._refused_after_error = 0
        self._prev_rejected = 0
        self._prev_restarts = 0
        self._nonfinite = {a: 0 for a in self._stream.axes}
        self._prev_nonfinite = dict(self._nonfinite)
        self._last_stamp = 0.0
        self.get_logger().info(f'MSDV reset: {why}')
        self._publish_state()

    # --- output --------------------------------------------------------------------------

    def state_message(self) -> MsdvState:
        """Return the current MSDV as a message."""
        res = self._stream.result()
        st = self._stream.stats()
        msg = MsdvState()
        msg.header.stamp = to_stamp(self._last_stamp) if self._last_stamp > 0 \
            else self.get_clock().now().to_msg()
        msg.duration_s = res.duration_s
        msg.axes = [MsdvAxis(axis=r.axis, weighting=r.weighting, k=r.k, msdv=r.msdv, rms=r.rms)
                    for r in res.axes.values()]
        msg.msdv_total = res.msdv_total
        msg.samples = st.accepted
        msg.rejected_samples = st.rejected + self._refused_after_error
        msg.restarts = st.restarts
        msg.valid = not self._rate_error
        msg.status = self._rate_error
        vi = res.vomiting_incidence_pct
        msg.vomiting_incidence_pct = float('nan') if vi is None else float(vi)
        return msg

    def _publish_state(self) -> None:
        self._pub_state.publish(self.state_message())

    def _measure_rate(self) -> float:
        now = node_seconds(self)
        t0, n0 = self._rx_window
        if now - t0 >= 1.0:
            self._input_rate = (self._rx_count - n0) / (now - t0)
            self._rx_window = (now, self._rx_count)
        return self._input_rate

    def _publish_diagnostics(self) -> None:
        st = self._stream.stats()
        rate = self._measure_rate()
        rejected = st.rejected + self._refused_after_error
        level, problems = self._problems(st, rejected)
        self._prev_rejected = rejected
        self._prev_restarts = st.restarts
        res = self._stream.result()
        message = '; '.join(problems) if problems else (
            f'MSDV_total {res.msdv_total:.3g} over {res.duration_s:.0f} s')
        values = {
            'input_rate_hz': f'{rate:.2f}',
            'configured_rate_hz': f'{self._stream.fs_hz:g}',
            'median_input_rate_hz': f'{st.input_rate_hz:.2f}',
            'samples_accepted': st.accepted,
            'samples_filled': st.filled,
            'rejected_samples': rejected,
            'rejected_nonfinite': st.rejected_nonfinite,
            'rejected_backwards': st.rejected_backwards,
            'rejected_early': st.rejected_early,
            'rejected_after_rate_error': self._refused_after_error,
            'gaps': st.restarts - st.back_jumps,
            'restarts': st.restarts,
            'clock_jumps_back': st.back_jumps,
            'gap_time_s': f'{st.gap_time_s:.2f}',
            'duration_s': f'{res.duration_s:.2f}',
            'msdv_total': f'{res.msdv_total:.6g}',
            **{f'msdv_{a}': f'{m:.6g}' for a, m in self._stream.msdv().items()},
            **{f'nonfinite_{a}': n for a, n in self._nonfinite.items()},
        }
        self._diag.publish(self._diag.status(DIAG_TASK, level, message, values))

    def _problems(self, st, rejected: int) -> tuple[Level, list[str]]:
        """Return the level and the problems seen since the last diagnostics."""
        problems = []
        level = Level.OK
        if self._rate_error:
            level = Level.ERROR
            problems.append(self._rate_error)
        now = node_seconds(self)
        if self._rx_count != self._rx_seen:  # received since the last diagnostics
            self._rx_seen, self._last_rx_wall = self._rx_count, now
        if self._last_rx_wall is None:
            level = max(level, Level.WARN)
            problems.append(f'no {names.VEHICLE_STATE} received yet')
        elif now - self._last_rx_wall > self._stale_s:
            level = max(level, Level.WARN)
            problems.append(f'no {names.VEHICLE_STATE} for {now - self._last_rx_wall:.1f} s')
        if rejected > self._prev_rejected:
            level = max(level, Level.WARN)
            bad = [f'{AXIS_FIELDS[a]} x{n - self._prev_nonfinite[a]}'
                   for a, n in self._nonfinite.items() if n > self._prev_nonfinite[a]]
            why = f' (not finite: {", ".join(bad)}; is the axis reported by this vehicle?)' \
                if bad else ''
            problems.append(f'{rejected - self._prev_rejected} samples rejected{why}')
        self._prev_nonfinite = dict(self._nonfinite)
        if st.restarts > self._prev_restarts:
            level = max(level, Level.WARN)
            problems.append(f'input gap: filters restarted ({st.restarts} so far)')
        return level, problems


def _factory() -> MsdvMonitorNode:
    try:
        return MsdvMonitorNode()
    except MsError as e:  # the library's error, as the node's: name the node in the message
        raise ConfigError(f'msdv_monitor: {e}') from e


def main(args: list[str] | None = None) -> int:
    """Run the MSDV monitor node."""
    return run_node(_factory, args, node_name='msdv_monitor')


if __name__ == '__main__':
    sys.exit(main())
