"""Write a synthetic study of the paper's size for the report benchmark.

``make_study.py DIR [--participants 47] [--minutes 25] [--rate 50]`` writes the study that
:func:`road2track_report.study.generate_study` builds (known effects, the plan, one MCAP file
per participant and condition) into ``DIR``: by default 47 participants x 2 conditions x 25 min
at 50 Hz, 94 runs of 75,000 vehicle states each, as in the paper.  ``DIR/study.json`` records
the spec; an existing folder written with the same spec is reused (nothing is written again).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
import shutil
import sys
import time


def make_study(folder: str | Path, participants: int = 47, minutes: float = 25.0,
               rate_hz: float = 50.0, seed: int = 7, problems: bool = False) -> Path:
    """Write (or reuse) the study in ``folder``; return the folder."""
    from road2track_report.study import StudySpec, generate_study

    spec = StudySpec(participants=participants, duration_s=60.0 * minutes,
                     vehicle_rate_hz=rate_hz, seed=seed, problems=problems)
    folder = Path(folder)
    stamp = folder / 'study.json'
    want = {k: (list(v) if isinstance(v, tuple) else v)
            for k, v in dataclasses.asdict(spec).items()}
    if stamp.is_file() and json.loads(stamp.read_text()) == want:
        return folder
    if folder.exists():
        shutil.rmtree(folder)
    generate_study(folder, spec)
    stamp.write_text(json.dumps(want, indent=2) + '\n')
    return folder


def main(argv: list[str] | None = None) -> int:
    """Write the study; print where and how long it took."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('folder')
    p.add_argument('--participants', type=int, default=47)
    p.add_argument('--minutes', type=float, default=25.0)
    p.add_argument('--rate', type=float, default=50.0, help='vehicle/state rate [Hz]')
    p.add_argument('--seed', type=int, default=7)
    p.add_argument('--problems', action='store_true', help='also write the problem runs')
    a = p.parse_args(argv)
    t0 = time.perf_counter()
    folder = make_study(a.folder, a.participants, a.minutes, a.rate, a.seed, a.problems)
    size = sum(f.stat().st_size for f in folder.rglob('*.mcap'))
    print(f'study in {folder}: {a.participants} participants x 2 conditions x {a.minutes:g} min '
          f'at {a.rate:g} Hz, {size / 1e6:.0f} MB ({time.perf_counter() - t0:.1f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
