# Simulated vehicle in the demo (start pose set per run from the plan's first point).
/**:
  ros__parameters:
    bus.interface: remote
    sim.rate_hz: 50.0
    noise.seed: 1
    # relaxed for a busy demo PC (default 0.3 s)
    follower.command_timeout_s: 1.0
