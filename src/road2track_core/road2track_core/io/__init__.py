"""road2track_core.io: the suite's files, in plain Python (no rclpy).

- :mod:`~road2track_core.io.files` — output guards (never write over an input), atomic writes,
  size-checked text reading;
- :mod:`~road2track_core.io.mcap_io` — the MCAP writer (ros2 profile, embedded ``ros2msg``
  definitions) and the one tolerant reader, with recovery of a file cut short;
- :mod:`~road2track_core.io.bag` — rosbag2 bag folders (``metadata.yaml``, split order);
- :mod:`~road2track_core.io.plan_files` — the plan MCAP file of a
  :class:`road2track_core.plan.TrackPlan`.
"""
