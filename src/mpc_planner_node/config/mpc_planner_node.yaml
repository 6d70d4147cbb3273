# mpc_planner parameters (ROS 2 params file). Generated from the node's Param rows
# by .venv/bin/python scripts/gen_params.py: change a row, not this file, and run it again.
#   mpc_planner_node --ros-args --params-file mpc_planner_node.yaml -p plan_file:=plan.mcap
#   Read-only (set at start-up) unless its comment says "changeable at run time".
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # Plan to publish: an MCAP or CSV written by "road2track plan".
    plan_file: ""
    # If set, refuse a plan whose SHA-256 differs (hex).
    expected_sha256: ""
    # Rate of plan/target [Hz]; 0 = the plan's own rate (1 / ts_s).
    #   range 0 to 1000
    rate_hz: 0.0
    # Publish every n-th plan point in plan/path.
    #   range 1 to 1000
    path.decimation: 1
    # Period of the /diagnostics status [s].
    #   range 0.1 to 60
    diagnostics.period_s: 1.0
