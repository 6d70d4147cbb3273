"""MISC logger: experimenter ratings, minute prompts, NDRT counts and the stop rule.

The face names the package's errors and its plain core; the node modules
(:mod:`.node`, :mod:`.participant_node`) import rclpy and are imported by module, so importing this
face loads no ROS.
"""

from misc_logger_node.beep import Beeper
from misc_logger_node.errors import BeepError, ConfigError, Error, OutputError, ScriptError
from misc_logger_node.output import (
    RunRecorder,
    atomic_write_text,
    rebuild_from_events,
    summary_csv_text,
    write_results,
)
from misc_logger_node.session import LoggerSettings, MiscSession, SessionMeta
from misc_logger_node.tui import TerminalUI, render

__all__ = [
    'BeepError', 'Beeper', 'ConfigError', 'Error', 'LoggerSettings', 'MiscSession', 'OutputError',
    'RunRecorder', 'ScriptError', 'SessionMeta', 'TerminalUI', 'atomic_write_text',
    'rebuild_from_events', 'render', 'summary_csv_text', 'write_results',
]
