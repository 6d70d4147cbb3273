"""Bringup: start the suite's nodes as processes with their parameters (a Python "launch")."""

from road2track.bringup.launch import (
    Launcher,
    LaunchError,
    NodeSpec,
    config_dir,
    find_executable,
    write_params_file,
)
from road2track.bringup.launch_xml import LaunchFileError, launch_file, load

__all__ = [
    'LaunchError', 'LaunchFileError', 'Launcher', 'NodeSpec', 'config_dir', 'find_executable',
    'launch_file', 'load', 'write_params_file',
]
