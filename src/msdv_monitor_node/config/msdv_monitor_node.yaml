# msdv_monitor parameters (ROS 2 params file). Generated from the node's Param rows
# by .venv/bin/python scripts/gen_params.py: change a row, not this file, and run it again.
#   msdv_monitor_node --ros-args --params-file msdv_monitor_node.yaml
#   Read-only (set at start-up) unless its comment says "changeable at run time".
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # Axes to integrate, any of x, y, z (accelerations) and roll, pitch, yaw (rates,
    # differentiated); the paper's study uses x and y.
    axes: ["x", "y"]
    # Nominal rate of vehicle/state [Hz]; the weighting filters are designed for it and a
    # different input rate is an error.
    #   range 10 to 1000
    input.fs_hz: 50.0
    # An input interval longer than this restarts the filters (the dose is kept) [s]; shorter
    # dropouts are interpolated.
    #   range 0.05 to 3600
    input.gap_s: 1.0
    # Largest relative error of the median input interval before the rate counts as
    # mismatched.
    #   range 0.01 to 0.49
    input.rate_tolerance: 0.2
    # Input time over which the input rate is checked [s].
    #   range 1 to 600
    input.rate_window_s: 10.0
    # Warn when no vehicle/state arrived for this long [s].
    #   range 0.1 to 3600
    input.stale_s: 2.0
    # Filter start: steady (as if the first sample had lasted forever; no transient from
    # offsets) or zero.
    filter.initial_state: "steady"
    # Rate of msdv/state [Hz].
    #   range 0.01 to 100
    publish.rate_hz: 1.0
    # Period of the /diagnostics status [s].
    #   range 0.1 to 60
    diagnostics.period_s: 1.0
    # Reset when the session topic announces a new run id.
    reset_on_new_session: true
    # Frequency weighting of axis x: wf, wd, wk, wc, we, none.
    weighting.x: "wf"
    # Frequency weighting of axis y: wf, wd, wk, wc, we, none.
    weighting.y: "wf"
    # Frequency weighting of axis z: wf, wd, wk, wc, we, none.
    weighting.z: "wf"
    # Frequency weighting of axis roll: wf, wd, wk, wc, we, none.
    weighting.roll: "wf"
    # Frequency weighting of axis pitch: wf, wd, wk, wc, we, none.
    weighting.pitch: "wf"
    # Frequency weighting of axis yaw: wf, wd, wk, wc, we, none.
    weighting.yaw: "wf"
    # Multiplying factor k of axis x in MSDV_total.
    #   range 0 to 100
    k.x: 1.0
    # Multiplying factor k of axis y in MSDV_total.
    #   range 0 to 100
    k.y: 1.0
    # Multiplying factor k of axis z in MSDV_total.
    #   range 0 to 100
    k.z: 1.0
    # Multiplying factor k of axis roll in MSDV_total.
    #   range 0 to 100
    k.roll: 1.0
    # Multiplying factor k of axis pitch in MSDV_total.
    #   range 0 to 100
    k.pitch: 1.0
    # Multiplying factor k of axis yaw in MSDV_total.
    #   range 0 to 100
    k.yaw: 1.0
