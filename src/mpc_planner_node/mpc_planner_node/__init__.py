"""Offline MPC planner (CasADi) that maps an on-road drive onto a compact test track.

Also the plan file format and the planner node.

The face names the errors, the configuration and the planning pipeline (plain Python; CasADi
is loaded when a plan is solved).  The node (:mod:`.node`) imports rclpy and is imported by
module.
"""

from mpc_planner_node.config import PlannerConfig, load_config
from mpc_planner_node.errors import ConfigError, Error
from mpc_planner_node.fidelity import format_report
from mpc_planner_node.pilot import format_pilot, plan_with_pilots
from mpc_planner_node.pipeline import (
    PlanFailedError,
    PlanOutput,
    check_plan_outputs,
    check_solved,
    plan_files,
    write_outputs,
    write_report,
)
from mpc_planner_node.reference import ReferenceDataError, read_reference
from mpc_planner_node.urban import urban_drive
from mpc_planner_node.urban import write_csv as write_urban_csv

__all__ = [
    'ConfigError', 'Error', 'PlanFailedError', 'PlanOutput', 'PlannerConfig',
    'ReferenceDataError', 'check_plan_outputs', 'check_solved', 'format_pilot', 'format_report',
    'load_config', 'plan_files', 'plan_with_pilots', 'read_reference', 'urban_drive',
    'write_outputs', 'write_report', 'write_urban_csv',
]
