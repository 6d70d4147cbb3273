# CAN bridge in the demo: the remote (python-can-remote) bus the demo serves, the demo's plan
# only (plan.expected_file is set per run), every frame published for the recorder.
/**:
  ros__parameters:
    bus.interface: remote
    plan.allow_unverified: false
    publish.frames: true
    publish.diagnostics_rate_hz: 1.0
    # Timeouts relaxed for a busy demo PC (the vehicle's are 0.25 s / 0.5 s; never use these
    # values on the test vehicle). mapping.file is set per run to mapping_demo.yaml beside
    # this file (the suite mapping with 1.0 s message timeouts).
    supervision.bus_silence_s: 1.0
    engage.target_timeout_s: 1.0
    engage.misc_timeout_s: 3.0      # the vehicle's: 2.0 s of misc/heartbeat silence
