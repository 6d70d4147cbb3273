"""The bridge's settings: the ``stream.*``, ``engage.*`` and ``supervision.*`` rows (no ROS).

:class:`BridgeSettings` is everything :class:`~can_bridge_node.bridge.BridgeCore` needs; the
node maps its parameters onto it once (``can_bridge_node.node.settings_from_params``).  The
``safety.*`` rows and limits are :mod:`can_bridge_node.safety`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from can_bridge_node.errors import ConfigError
from can_bridge_node.misc_watch import TIMEOUT_PARAM as MISC_TIMEOUT_PARAM
from can_bridge_node.plan import normalize_sha256
from can_bridge_node.safety import SafetyLimits
from road2track_core import Param, check_fields
from road2track_core.can import BusSettings

#: The ``stream.*`` parameters: the one place of their names, defaults, ranges and descriptions
#: (the node declares them, :class:`StreamSettings` checks its fields against them).
STREAM_PARAMS = (
    Param('stream.lookahead_s', 8.0, 'plan time streamed ahead of the vehicle progress [s]',
          True, 0.5, 120.0, field='lookahead_s'),
    Param('stream.rate_hz', 20.0, 'rate of path streaming and command frames [Hz]', True,
          1.0, 200.0, field='rate_hz'),
    Param('stream.max_new_points_per_tick', 40, 'new plan points sent per cycle at most', True,
          1, 1000, field='max_new_points_per_tick'),
    Param('stream.refresh_points_per_tick', 4, 'window points re-sent per cycle (round robin)',
          True, 0, 1000, field='refresh_points_per_tick'),
    Param('stream.heartbeat_rate_hz', 10.0, 'heartbeat frame rate [Hz]', True, 0.1, 100.0,
          field='heartbeat_rate_hz'),
)

#: The ``engage.*`` / ``supervision.*`` timing parameters and the pose tolerance of
#: :class:`BridgeSettings`.
SUPERVISION_PARAMS = (
    Param('engage.target_timeout_s', 0.5, 'plan/target silence that counts as plan lost [s]',
          True, 0.05, 10.0, field='target_timeout_s'),
    Param('supervision.bus_silence_s', 0.25, 'no frame at all for this long: bus silent [s]',
          True, 0.02, 10.0, field='bus_silence_s'),
    Param('supervision.reconnect_min_s', 0.1, 'first reconnect delay [s] (doubles)', True,
          0.01, 10.0, field='reconnect_min_s'),
    Param('supervision.reconnect_max_s', 2.0, 'largest reconnect delay [s]', True, 0.01, 60.0,
          field='reconnect_max_s'),
    Param('safety.pose_tolerance_m', 1.0, 'a reported vehicle position this far outside the '
          'test area (or inside a no-go zone) stops the vehicle [m] (buses that report a pose)',
          True, 0.01, 50.0, field='pose_tolerance_m'),
    MISC_TIMEOUT_PARAM,  # engage.misc_timeout_s: can_bridge_node.misc_watch
)


@dataclass(frozen=True)
class StreamSettings:
    """How the plan is streamed to the path follower.

    :param lookahead_s: window of plan time ahead of the vehicle's progress [s].
    :param rate_hz: streaming / command frame rate [Hz].
    :param max_new_points_per_tick: points entering the window sent per tick at most.
    :param refresh_points_per_tick: points of the window re-sent per tick (round robin), so a
        follower that missed a frame gets it again.
    :param heartbeat_rate_hz: heartbeat frame rate [Hz].
    """

    lookahead_s: float = 8.0
    rate_hz: float = 20.0
    max_new_points_per_tick: int = 40
    refresh_points_per_tick: int = 4
    heartbeat_rate_hz: float = 10.0

    def __post_init__(self) -> None:
        check_fields(self, STREAM_PARAMS, ConfigError)


@dataclass(frozen=True)
class BridgeSettings:
    """Everything the bridge core needs; the node maps its parameters onto this once.

    :param bus: transport settings.
    :param mapping: vehicle-bus mapping file (bundled name or path).
    :param dbc: DBC overriding the mapping's ``dbc`` entry ('' = the mapping's).
    :param stream: streaming settings.
    :param safety: safety limits.
    :param expected_sha256: the only plan SHA-256 the bridge streams ('' = see below).
    :param allow_unverified_plan: with no expected hash, stream any self-consistent plan
        (demo / simulation only).
    :param require_planner_target: engage only while the planner publishes ``plan/target``.
    :param target_timeout_s: ``plan/target`` silence that counts as the plan lost [s].
    :param bus_silence_s: no frame at all for this long is reported as a silent bus [s].
    :param reconnect_min_s: first reconnect delay [s] (doubles up to ``reconnect_max_s``).
    :param reconnect_max_s: largest reconnect delay [s].
    :param pose_tolerance_m: a reported vehicle position this far outside the test area
        (``safety.area``: its outer ring, or into a no-go zone; the box by default) latches a
        safety stop [m] (only where the bus reports a pose).
    :param require_misc_logger: engage only while the MISC logger beats
        (:meth:`BridgeCore.on_misc_heartbeat`); its silence after engaging latches a stop
        (``abort``). The node's parameter ``engage.require_misc_logger`` defaults to true; the
        core alone (lock-step simulations, replays, benchmarks) has no graph to hear a logger
        in, so here the default is false.
    :param misc_timeout_s: heartbeat silence that counts as the logger lost [s].
    """

    bus: BusSettings = field(default_factory=BusSettings)
    mapping: str = 'mapping_road2track.yaml'
    dbc: str = ''
    stream: StreamSettings = field(default_factory=StreamSettings)
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    expected_sha256: str = ''
    allow_unverified_plan: bool = False
    require_planner_target: bool = True
    target_timeout_s: float = 0.5
    bus_silence_s: float = 0.25
    reconnect_min_s: float = 0.1
    reconnect_max_s: float = 2.0
    pose_tolerance_m: float = 1.0
    require_misc_logger: bool = False
    misc_timeout_s: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'expected_sha256',
                           normalize_sha256(self.expected_sha256, 'plan.expected_sha256'))
        check_fields(self, SUPERVISION_PARAMS, ConfigError)
        if self.reconnect_max_s < self.reconnect_min_s:
            raise ConfigError(f'reconnect_max_s ({self.reconnect_max_s}) must be >= '
                              f'reconnect_min_s ({self.reconnect_min_s})')

