"""The bridge's plan streamer: the verified plan as path, command and heartbeat frames (no ROS).

:class:`PlanStreamer` holds the plan being streamed, follows the vehicle's progress along it
(the follower's index, the nearest point to the reported pose, or the planner's target index;
see the package README's order) and builds each cycle's frames: a window of path points
``stream.lookahead_s`` ahead of the progress (new points first, then a few re-sent round
robin), the command frame (engage / stop / speed request) and, at ``stream.heartbeat_rate_hz``,
the heartbeat and plan-info frames.  Every point is checked against the safety limits, and
every frame is decoded back after encoding and checked again (:class:`FrameEncoder`), before
it may be sent.  What to engage and when to stop is the bridge's
(:class:`~can_bridge_node.bridge.BridgeCore`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from can_bridge_node.decoder import DecodedState
from can_bridge_node.errors import SafetyError
from can_bridge_node.safety import SafetyLimits
from can_bridge_node.stoplatch import STOP_REASONS
from road2track_core import TrackPlan
from road2track_core.area import paper_rectangle
from road2track_core.can import Codec, suite_codec

#: BridgeState values of the R2T_Heartbeat frame
BRIDGE_STATES = {'init': 0, 'waiting_plan': 1, 'ready': 2, 'streaming': 3, 'stopping': 4,
                 'fault': 5}
#: a vehicle state older than this is not used for the streaming progress or the pose check [s]
STATE_FRESH_S = 0.5
#: a plan point is at most this many points (uint16 index)
MAX_POINTS = 65535
#: the area a plan that records none was made for: the paper's rectangle (its SHA-256)
DEFAULT_AREA_SHA256 = paper_rectangle().sha256


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def plan_area_sha256(plan: TrackPlan, declared: str | None = None) -> str:
    """The SHA-256 of the area ``plan`` was made for.

    :param declared: the ``area_sha256`` its message carried (None: not from a message; then
        the plan's own :attr:`~TrackPlan.area`).  '' (and a plan with no area) means the paper's
        rectangle, :data:`DEFAULT_AREA_SHA256`.
    """
    if declared is None:
        declared = plan.area_sha256
    return declared or DEFAULT_AREA_SHA256


class FrameEncoder:
    """The suite's frames as the bridge sends them: encoded with rolling counters, checked."""

    def __init__(self) -> None:
        self.codec: Codec = suite_codec()
        self._counter: dict[str, int] = {}

    def encode(self, name: str, signals: dict[str, float]) -> tuple[int, bytes]:
        """Return ``(can id, payload)`` of message ``name`` with its next rolling counter."""
        c = self._counter.get(name, 0)
        data = self.codec.encode(name, signals, counter=c)
        self._counter[name] = (c + 1) % 16
        return self.codec.message(name).frame_id, data

    def check(self, name: str, data: bytes, lim: SafetyLimits) -> None:
        """Decode what is about to be sent and check the decoded values (quantised).

        :raises SafetyError: a value beyond ``lim``, or engage and stop requested together.
        """
        _, v, _ = self.codec.decode(self.codec.message(name).frame_id, data)
        what = f'{name} frame'
        if name == 'R2T_PathPos':
            lim.check_position(v['PosX'], v['PosY'], f'{what} (point {int(v["PointIndex"])})')
        elif name == 'R2T_PathVel':
            lim.check_speed(v['Speed'], f'{what} (point {int(v["PointIndex"])})')
        elif name == 'R2T_Command':
            lim.check_speed(v['SpeedRequest'], f'{what} speed request')
            if v['EngageRequest'] and v['StopRequest']:
                raise SafetyError(f'{what}: engage and stop requested together')


class PlanStreamer:
    """The plan, the progress along it and the frames that stream it (module docstring).

    :param settings: the bridge's :class:`~can_bridge_node.settings.BridgeSettings` (its
        ``safety`` is read at every check, so a replaced one applies at once).
    :param encoder: the frame encoder (shared with nothing else: one counter per message).
    """

    def __init__(self, settings: Any, encoder: FrameEncoder) -> None:
        self.settings = settings
        self.encoder = encoder
        self.plan: TrackPlan | None = None
        #: the area the loaded plan was made for (its SHA-256)
        self.plan_area_sha256 = ''
        self.progress = 0
        #: where the progress comes from: follower, pose, planner, held or none
        self.progress_source = 'none'
        self.window_end = -1
        self._sent_hi = -1
        self._refresh_next = 0
        self.target_index: int | None = None
        self.target_time = -math.inf
        self._last_hb = -math.inf

    # -- the plan -----------------------------------------------------------------------------
    def refusal(self, plan: TrackPlan, area_sha256: str, engaged: bool) -> str:
        """Why ``plan`` (made for the area ``area_sha256``) may not be streamed ('' = it may).

        Checked in order: its points hash to its ``sha256`` field; that is the expected plan
        (or unverified plans are allowed); it was made for the bridge's area; the vehicle is
        not engaged; it fits the frames' index; every point is within the safety limits.
        """
        s = self.settings
        guarded = s.safety.area_sha256
        if plan.declared_sha256 != plan.sha256:  # the content hash is always checked
            return (f'plan {plan.plan_id!r}: its sha256 field {plan.declared_sha256[:12]}'
                    f'... does not match its points ({plan.sha256[:12]}...)')
        if s.expected_sha256 and plan.sha256 != s.expected_sha256:
            return (f'plan {plan.plan_id!r} has SHA-256 {plan.sha256[:12]}..., expected '
                    f'{s.expected_sha256[:12]}... (plan.expected_sha256)')
        if not s.expected_sha256 and not s.allow_unverified_plan:
            return (f'plan {plan.plan_id!r} not streamed: no plan.expected_sha256 / '
                    f'plan.expected_file is set (and plan.allow_unverified is false)')
        if area_sha256 != guarded:
            return (f'plan {plan.plan_id!r} was made for area {area_sha256}, but the bridge '
                    f'guards area {guarded} ({s.safety.guarded.describe()}); not streamed')
        if engaged:
            return f'plan {plan.plan_id!r} rejected: the vehicle is engaged on another plan'
        if len(plan) > MAX_POINTS:
            return f'plan {plan.plan_id!r} has {len(plan)} points; at most {MAX_POINTS} fit'
        try:
            for i in range(len(plan)):
                self.check_point(plan, i)
        except SafetyError as e:
            return f'plan {plan.plan_id!r} breaks a safety limit: {e}'
        return ''

    def load(self, plan: TrackPlan, area_sha256: str) -> None:
        """Stream ``plan`` (verified by :meth:`refusal`) from its first point."""
        self.plan, self.plan_area_sha256 = plan, area_sha256
        self.progress, self.window_end, self._sent_hi, self._refresh_next = 0, -1, -1, 0

    def resume(self) -> None:
        """After a cleared stop: keep the progress, stream the window afresh."""
        self.window_end, self._sent_hi = -1, self.progress - 1

    def on_target(self, index: int, now: float) -> None:
        """The planner's current target index (``plan/target``)."""
        self.target_index = int(index)
        self.target_time = now

    def armed(self, now: float) -> bool:
        """True while the planner's target arrives (or it is not required)."""
        s = self.settings
        return (not s.require_planner_target) or now - self.target_time <= s.target_timeout_s

    def planner_finished(self) -> bool:
        """True when the planner's last target was the plan's last point."""
        return (self.plan is not None and self.target_index is not None
                and self.target_index >= len(self.plan) - 1)

    def at_end(self) -> bool:
        """True when the progress reached the plan's last point."""
        return self.plan is not None and self.progress >= len(self.plan) - 1

    # -- progress -----------------------------------------------------------------------------
    def update_progress(self, now: float, latest: tuple[DecodedState | None, float],
                        reports_progress: bool) -> None:
        """Advance :attr:`progress` from the vehicle's feedback (see the README's order).

        The planner's target index (plan time since the start) is the source only for a car
        whose mapping reports neither the follower index nor a pose.  A car that reports them
        but whose last state is older than :data:`STATE_FRESH_S` (the bridge or the bus stalled
        for a moment) keeps its progress until the next state: the time index runs ahead of a
        car that is behind the plan, and progress never goes back.

        :param latest: the last vehicle state and its receive time.
        :param reports_progress: the mapping reads the follower's index or the pose.
        """
        plan = self.plan
        n = len(plan)
        st = latest[0] if now - latest[1] < STATE_FRESH_S else None
        idx = None
        if st is None and reports_progress:
            self.progress_source = 'held'
            return
        self.progress_source = 'none'
        if st is not None and 'follow_index' in st.extra and st.extra.get('engaged', 0) >= 1:
            idx = int(st.extra['follow_index'])
            self.progress_source = 'follower'
        elif st is not None and st.has_pose:
            self.progress_source = 'pose'
            lo = max(0, self.progress - 10)
            hi = min(n, max(self.window_end, self.progress) + 50)
            d2 = (plan.x_m[lo:hi] - st.values['x_m']) ** 2 + \
                 (plan.y_m[lo:hi] - st.values['y_m']) ** 2
            idx = lo + int(np.argmin(d2))
        elif self.target_index is not None:
            idx = self.target_index
            self.progress_source = 'planner'
        if idx is not None:
            self.progress = max(self.progress, min(max(idx, 0), n - 1))

    # -- frames -------------------------------------------------------------------------------
    def check_point(self, plan: TrackPlan, i: int) -> None:
        """:raises SafetyError: plan point ``i`` is beyond a safety limit (position, v, a)."""
        lim = self.settings.safety
        what = f'plan point {i}'
        lim.check_position(float(plan.x_m[i]), float(plan.y_m[i]), what)
        lim.check_speed(float(plan.v_mps[i]), what)
        lim.check_accel(float(plan.ax_mps2[i]), float(plan.ay_mps2[i]), what)

    def _window(self) -> list[int]:
        """The indices to send this cycle: new ones entering the window, then re-sent ones."""
        st = self.settings.stream
        plan = self.plan
        ahead = int(math.ceil(st.lookahead_s / plan.ts_s)) if plan.ts_s > 0 else 80
        self.window_end = min(len(plan) - 1, self.progress + ahead)
        start = max(self._sent_hi + 1, self.progress)
        new = list(range(start, min(self.window_end, start + st.max_new_points_per_tick - 1) + 1))
        refresh: list[int] = []
        lo, hi = self.progress, max(self._sent_hi, self.progress - 1)
        if st.refresh_points_per_tick and hi >= lo:
            k = max(self._refresh_next, lo)
            for _ in range(min(st.refresh_points_per_tick, hi - lo + 1)):
                if k > hi:
                    k = lo
                refresh.append(k)
                k += 1
            self._refresh_next = k
        if new:
            self._sent_hi = new[-1]
        return new + refresh

    def path_frames(self) -> list[tuple[int, bytes]]:
        """Return the cycle's path frames (R2T_PathPos, R2T_PathVel per point).

        :raises SafetyError: a point or a frame beyond the safety limits (none is sent).
        """
        plan = self.plan
        sent_hi = self._sent_hi
        frames = []
        try:
            for i in self._window():
                self.check_point(plan, i)
                for name, sig in (
                        ('R2T_PathPos', {'PointIndex': i, 'PosX': float(plan.x_m[i]),
                                         'PosY': float(plan.y_m[i])}),
                        ('R2T_PathVel', {'PointIndex': i,
                                         'Heading': _wrap(float(plan.psi_rad[i])),
                                         'Speed': float(plan.v_mps[i]),
                                         'StopPoint': int(bool(plan.stop[i]))})):
                    fid, data = self.encoder.encode(name, sig)
                    self.encoder.check(name, data, self.settings.safety)
                    frames.append((fid, data))
        except SafetyError:
            self._sent_hi = sent_hi   # nothing of this cycle went out
            raise
        return frames

    def command_frame(self, engaged: bool, stop_reason: str) -> tuple[tuple[int, bytes], str]:
        """The command frame, and why it broke a safety limit ('' = it did not).

        A command frame beyond a limit is never sent: a plain stop request (``safety_limit``)
        is returned in its place.
        """
        plan = self.plan
        stop = stop_reason != 'none'
        speed = 0.0
        if plan is not None and engaged and not stop:
            speed = float(plan.v_mps[self.progress])
        sig = {'EngageRequest': int(engaged and not stop), 'StopRequest': int(stop),
               'StopReason': STOP_REASONS[stop_reason], 'SpeedRequest': speed,
               'ProgressIndex': self.progress if plan is not None else 0,
               'WindowEndIndex': max(self.window_end, 0)}
        fid, data = self.encoder.encode('R2T_Command', sig)
        try:
            self.encoder.check('R2T_Command', data, self.settings.safety)
        except SafetyError as e:  # never send it; send a plain stop request instead
            return self.encoder.encode('R2T_Command', {
                'StopRequest': 1, 'StopReason': STOP_REASONS['safety_limit']}), str(e)
        return (fid, data), ''

    def heartbeat_frames(self, now: float, state: str) -> list[tuple[int, bytes]]:
        """The heartbeat and plan-info frames when due at ``stream.heartbeat_rate_hz``."""
        if now - self._last_hb < 1.0 / self.settings.stream.heartbeat_rate_hz:
            return []
        self._last_hb = now
        plan = self.plan
        frames = [self.encoder.encode('R2T_Heartbeat', {
            'BridgeState': BRIDGE_STATES[state],
            'PlanHash': plan.hash32 if plan is not None else 0,
            'PlanLength': len(plan) if plan is not None else 0})]
        if plan is not None:
            frames.append(self.encoder.encode('R2T_PlanInfo', {
                'PlanStep': plan.ts_s, 'PlanLength': len(plan),
                'PlanHashLow': int(plan.sha256[8:12], 16) if plan.hash32 else 0}))
        return frames
