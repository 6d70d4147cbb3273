"""recorder_node: the suite's recorder and player, each a thin node over a plain core.

- :mod:`recorder_node.recorder` — the recording core: one crash-safe MCAP file (or rosbag2 bag
  of splits) per run, its metadata, recovery after a crash;
- :mod:`recorder_node.node` — ``recorder_node``: subscribes to every topic and hands the
  messages to the core;
- :mod:`recorder_node.replay` — the replay core: recorded messages and raw CAN frames at their
  recorded timing;
- :mod:`recorder_node.player_node` — ``player_node``: publishes a recording (and its CAN frames).

The face names the errors and the two plain cores; the node modules import rclpy and are
imported by module, so importing this face loads no ROS.
"""

from recorder_node.errors import ConfigError, Error
from recorder_node.recorder import (
    SESSION_RECORD,
    McapRecorder,
    RecorderSettings,
    recover,
    session_record,
    topic_matches,
)
from recorder_node.replay import ReplayError, check_splits, iter_raw, topics_of

__all__ = [
    'SESSION_RECORD', 'ConfigError', 'Error', 'McapRecorder', 'RecorderSettings', 'ReplayError',
    'check_splits', 'iter_raw', 'recover', 'session_record', 'topic_matches', 'topics_of',
]
