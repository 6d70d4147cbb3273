# MSDV monitor parameters (ROS params-file format):
#   msdv_monitor_node --ros-args --params-file msdv_monitor_node.yaml
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    axes: ["x", "y"]              # the paper's study: longitudinal and lateral only
    input.fs_hz: 50.0             # vehicle/state rate (the e-Golf bus: 50 Hz)
    input.gap_s: 1.0              # longer silence restarts the filters (dose kept)
    input.rate_tolerance: 0.2     # median input interval within 20 % of 1/fs
    input.rate_window_s: 10.0
    input.stale_s: 2.0            # warn when vehicle/state stops for 2 s
    filter.initial_state: "steady"
    publish.rate_hz: 1.0          # msdv/state
    diagnostics.period_s: 1.0
    reset_on_new_session: true
    weighting.x: "wf"
    weighting.y: "wf"
    weighting.z: "wf"
    weighting.roll: "wf"
    weighting.pitch: "wf"
    weighting.yaw: "wf"
    k.x: 1.0
    k.y: 1.0
    k.z: 1.0
    k.roll: 1.0
    k.pitch: 1.0
    k.yaw: 1.0
