"""Study-sized report benchmark: ``road2track report`` on the paper's 47 x 2 x 25-minute study.

Run: ``.venv/bin/python benchmarks/bench_report.py [--study DIR] [--participants 47]``.
The synthetic study (``benchmarks/make_study.py``: 94 runs at 50 Hz, 7 million vehicle
states) is written once into ``--study`` and reused.  Prints the wall time of the whole
``road2track report`` command (a fresh process: imports, reading, analysis, figures, writing),
its CPU time and the load average around it; target (issue 19): at most 120 s on the 2-core
machine.  Beside it, the reading of a few runs through the fast path (message index +
vectorised CDR, :func:`road2track_core.io.read_file`) against the plain one (every message
parsed and decoded) is timed in this process, as a ratio measured in the same run.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import resource
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

from make_study import make_study  # noqa: E402

TARGET_S = 120.0


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def time_report(study: Path, out: Path, jobs: int) -> tuple[float, float, int, str]:
    """Run ``road2track report`` once; return (wall s, CPU s, exit status, last lines)."""
    cmd = [sys.executable, '-m', 'road2track.cli', 'report', str(study), '-o',
           str(out / 'report.html'), '--jobs', str(jobs)]
    cpu0, t0 = _cpu_children(), time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - cpu0
    tail = '\n'.join((proc.stdout + proc.stderr).strip().splitlines()[-4:])
    return wall, cpu, proc.returncode, tail


def time_reading(files: list[Path]) -> tuple[float, float]:
    """CPU seconds per run reading ``files`` (fast path, plain path)."""
    from road2track_report.runs import _read_file

    out = []
    for vectorised in (True, False):
        t0 = time.process_time()
        for f in files:
            _read_file(f, vectorised=vectorised)
        out.append((time.process_time() - t0) / len(files))
    return out[0], out[1]


def main(argv: list[str] | None = None) -> int:
    """Write (or reuse) the study, time the report, print MET / NOT MET."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--study', default=str(Path(tempfile.gettempdir()) / 'road2track-study'),
                   help='folder of the synthetic study (written once, then reused)')
    p.add_argument('--participants', type=int, default=47)
    p.add_argument('--minutes', type=float, default=25.0)
    p.add_argument('--rate', type=float, default=50.0)
    p.add_argument('--jobs', type=int, default=0, help="report --jobs (0: one per core)")
    p.add_argument('--repeat', type=int, default=1, help='report runs (the best is kept)')
    a = p.parse_args(argv)
    t0 = time.perf_counter()
    study = make_study(a.study, a.participants, a.minutes, a.rate)
    runs = sorted((study / 'runs').glob('*.mcap'))
    n_states = int(a.participants * 2 * a.minutes * 60 * a.rate)
    print(f'study    {study}: {len(runs)} runs ({a.participants} participants x 2 conditions '
          f'x {a.minutes:g} min at {a.rate:g} Hz, about {n_states / 1e6:.1f} M vehicle states); '
          f'ready in {time.perf_counter() - t0:.0f} s')
    fast, plain = time_reading(runs[:2])
    print(f'reading  {fast:.2f} s CPU per run (message index + vectorised CDR) vs {plain:.2f} s '
          f'plain (every message parsed and decoded): {plain / fast:.1f}x')
    best = None
    for _ in range(a.repeat):
        with tempfile.TemporaryDirectory(prefix='r2t-bench-report-') as tmp:
            load0 = os.getloadavg()[0]
            wall, cpu, code, tail = time_report(study, Path(tmp), a.jobs)
            load1 = os.getloadavg()[0]
        if code != 0:
            print(f'report failed (exit {code}):\n{tail}')
            return 1
        print(f'report   {wall:.1f} s wall, {cpu:.1f} s CPU ({cpu / wall:.2f} cores), load '
              f'average {load0:.1f} -> {load1:.1f} on {os.cpu_count()} cores')
        best = wall if best is None else min(best, wall)
    full = a.participants == 47 and a.minutes == 25 and a.rate == 50
    verdict = 'MET' if best <= TARGET_S else 'NOT MET'
    print(f'target   <= {TARGET_S:.0f} s for the study-sized report: {best:.1f} s: {verdict}'
          + ('' if full else ' (not the full study size)'))
    return 0


if __name__ == '__main__':
    sys.exit(main())
