# Recorder in the demo: every topic, crash-safe chunks every 0.5 s.
/**:
  ros__parameters:
    discovery.interval_s: 0.5
    storage.chunk_interval_s: 0.5
    storage.compression: zstd
    status.log_period_s: 10.0
    session.condition: test-track
