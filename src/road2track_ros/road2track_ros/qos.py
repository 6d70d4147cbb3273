"""QoS profiles used across the suite (one place, so publishers and subscribers agree)."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Latched data a late joiner must still get: the plan, its path, the session.
LATCHED = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Streams that are recorded and must not be dropped by a slow reader (50 Hz bus, CAN frames).
#: Reliable with a deep queue: 1000 samples is 20 s of the 50 Hz bus and leaves DDS 50 ms to
#: repair a lost sample of a 20 kHz burst (200 lost messages in recorder benchmarks).
STREAM = QoSProfile(
    depth=1000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Events that must all arrive (ratings, prompts, aborts); transient local so a recorder that
#: starts late still sees the last few.
EVENTS = QoSProfile(
    depth=50,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Status that is only ever looked at live (MSDV state, diagnostics).
STATUS = QoSProfile(
    depth=10,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
