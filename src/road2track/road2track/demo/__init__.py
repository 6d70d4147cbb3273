"""The closed-loop demo: an on-road drive recreated on the 175 m x 70 m track, end to end.

Steps (each printed as it happens):

1. **On-road drive**: the seeded synthetic urban drive of :mod:`road2track.onroad` written as a
   suite recording (``onroad.mcap``), or the first ``duration_s`` of a real on-road recording.
2. **Plan** it onto the track with :mod:`mpc_planner_node.pipeline` (the paper's MPC):
   ``plan.mcap``, ``plan_report.json``, ``plan.png``; on the test area of ``area`` (a polygon
   with no-go zones, as ``road2track plan --area``) if given, else the paper's rectangle. The
   simulated vehicle drives on the plan's area and the bridge guards it.
3. **Drive** it in closed loop: the CAN bus (a python-can-remote server on loopback), the
   simulated vehicle, the CAN bridge (streaming only this plan's SHA-256), the planner node,
   the MSDV monitor, the MISC logger with a scripted participant, and the recorder (the
   rosbag2 bag ``run/``), started as processes from ``launch/demo.launch.xml`` (which includes
   the vehicle PC's ``vehicle.launch.xml``) with the parameter files of ``config/demo``. By default
   the drive runs in real time: the bridge, the vehicle bus and the planner's targets are
   clocked by the wall clock, as on the vehicle. With ``speed`` it runs in simulated time:
   ``clock_node`` publishes ``/clock`` in steps of :data:`SIM_CLOCK_STEP_S`, in lock-step with
   the simulated vehicle, the bridge and the planner; every node (and the demo's own monitor)
   runs with ``use_sim_time``, so the drive is the same at whatever speed the machine reaches.
4. **Compare**: the paper's MSDV table (generated / % / simulated test-track / % / on-road, by
   :mod:`road2track_report.analysis`, the same numbers ``road2track report`` gives) and the
   figure of the driven path on the track (``path.png``).

:func:`run_demo` does it all and returns a :class:`DemoResult`. One module per step:
:mod:`.inputs` (1), :mod:`.plan_cache` (2), :mod:`.graph` with the rclpy
:mod:`.monitor` (3), :mod:`.compare` (4); :mod:`.settings` holds what the demo is asked and
returns, :mod:`.run` strings the steps together in one folder.
"""

from road2track.demo.compare import format_table, msdv_table, path_figure
from road2track.demo.graph import SETTLE_S, SIM_CLOCK_STEP_S, drive_plan, own_domain, with_area
from road2track.demo.inputs import onroad_participant, plan_reference_file, trim_recording
from road2track.demo.plan_cache import (
    PLAN_FILES,
    cached_plan,
    default_plan_cache,
    plan_cache_key,
    plan_drive,
)
from road2track.demo.run import default_out_dir, env_ok, plan_area, run_demo
from road2track.demo.settings import (
    DEFAULT_DURATION_S,
    PARTICIPANT,
    RUN_NAME,
    DemoError,
    DemoResult,
    DemoSettings,
    InputError,
    demo_area,
    load_sim_params,
    planner_config,
)

__all__ = [
    'DEFAULT_DURATION_S', 'PARTICIPANT', 'PLAN_FILES', 'RUN_NAME', 'SETTLE_S', 'SIM_CLOCK_STEP_S',
    'DemoError', 'DemoResult', 'DemoSettings', 'InputError', 'cached_plan', 'default_out_dir',
    'default_plan_cache', 'demo_area', 'drive_plan', 'env_ok', 'format_table',
    'load_sim_params', 'msdv_table', 'onroad_participant', 'own_domain', 'path_figure',
    'plan_area', 'plan_cache_key', 'plan_drive', 'plan_reference_file', 'planner_config',
    'run_demo', 'trim_recording', 'with_area',
]
