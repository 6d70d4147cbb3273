"""Measured numbers for the MISC logger's pure core (run: .venv/bin/python <this file>).

1. A 25-minute session ticked at the node's 20 Hz (30,000 ticks) with an answer every minute,
   on a fake clock: how long the rules take per tick.
2. The same with the run files (event log fsync'ed per line): latency of one rating from
   entry to "on disk", p50/p99.
3. motion_sickness.misc.minute_series + summarize for a 26-minute run, per run.
"""

import statistics
import tempfile
import time

from misc_logger_node.output import RunRecorder
from misc_logger_node.session import FakeClock, LoggerSettings, MiscSession, SessionMeta
from motion_sickness import misc


def session_run(sinks=()):
    """Run one 25-minute session; return the tick count and the rating entry latencies."""
    clock = FakeClock()
    s = MiscSession(SessionMeta('P01', 'test-track', 1, 1500.0, run_id='bench'),
                    LoggerSettings(), clock, sinks=list(sinks))
    s.start()
    latencies = []
    ticks = 0
    while s.running:
        clock.advance(0.05)
        s.tick()
        ticks += 1
        t = s.run_time()
        if s.running and abs(t % 60.0 - 3.0) < 0.025:
            t0 = time.perf_counter()
            s.submit(min(int(t // 300), 5), 'service')
            latencies.append(time.perf_counter() - t0)
    return ticks, latencies


def main() -> None:
    """Print the three measurements."""
    t0 = time.perf_counter()
    ticks, _ = session_run()
    dt = time.perf_counter() - t0
    print(f'1. 25-min session, {ticks} ticks at 20 Hz, no files: {dt * 1e3:.1f} ms total, '
          f'{dt / ticks * 1e6:.1f} us per tick')

    with tempfile.TemporaryDirectory() as d:
        rec = RunRecorder(d, LoggerSettings())
        rec.bind(SessionMeta('P01', 'test-track', 1, 1500.0, run_id='bench'))
        t0 = time.perf_counter()
        ticks, lat = session_run([rec])
        dt = time.perf_counter() - t0
        rec.close()
    lat_ms = sorted(x * 1e3 for x in lat)
    p99 = lat_ms[min(len(lat_ms) - 1, int(0.99 * len(lat_ms)))]
    print(f'2. same with fsync\'ed run files: {dt * 1e3:.1f} ms total; rating entry -> on disk '
          f'p50 {statistics.median(lat_ms):.2f} ms, p99 {p99:.2f} ms, max {lat_ms[-1]:.2f} ms '
          f'({len(lat_ms)} ratings)')

    ratings = [(60.0 * k + 3.0, min(k // 5, 5)) for k in range(26)]
    cfg = misc.SeriesConfig()
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        series = misc.minute_series(ratings, 1520.0, cfg)
        misc.summarize(ratings, series, 1520.0, misc.END_PLANNED_DURATION, cfg, 16)
    dt = time.perf_counter() - t0
    print(f'3. minute_series + summarize of a 26-minute run: {dt / n * 1e6:.0f} us per run '
          f'({n} runs in {dt * 1e3:.0f} ms)')


if __name__ == '__main__':
    main()
