# Planner node parameters (ROS params-file format):
#   mpc_planner_node --ros-args --params-file mpc_planner_node.yaml -p plan_file:=plan.mcap
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    plan_file: ""            # MCAP or CSV written by "road2track plan" (required)
    expected_sha256: ""      # refuse any other plan (hex SHA-256 from the plan report)
    rate_hz: 0.0             # plan/target rate; 0 = the plan's own rate (10 Hz for Ts = 0.1 s)
    path.decimation: 1       # every n-th point in plan/path
    diagnostics.period_s: 1.0
