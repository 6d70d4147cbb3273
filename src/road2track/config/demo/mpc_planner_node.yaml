# Planner node in the demo (plan_file and expected_sha256 set per run).
/**:
  ros__parameters:
    diagnostics.period_s: 0.5
