# MSDV monitor in the demo: the paper's axes (x, y), published once a second.
/**:
  ros__parameters:
    axes: ["x", "y"]
    publish.rate_hz: 1.0
