"""Repair of crashed recordings: a file or bag cut short rewritten complete and indexed (no rclpy).

:func:`recover` (``road2track record --recover``) writes a repaired copy; :func:`repair` mends a
recording in place (the launcher calls it when a recorder dies). Both rest on
:func:`road2track_core.io.recover`, which never modifies its input.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from road2track_core.io import bag, is_complete, iter_records
from road2track_core.io import recover as recover_mcap
from road2track_core.io.files import fsync_dir


def recover(src: str | os.PathLike, dst: str | os.PathLike | None = None) -> dict[str, Any]:
    """Rewrite a truncated recording as a complete, indexed MCAP file, or a bag as a bag.

    :param src: the damaged file, or a bag directory (never modified).
    :param dst: output; default ``<src stem>.recovered.mcap`` beside a file, and the bag
        directory ``<src>_recovered`` beside a bag: every MCAP file of the bag rewritten
        complete, and a ``metadata.yaml`` rebuilt from them (like ``ros2 bag reindex``).
    :returns: the summary of :func:`road2track_core.io.recover` plus ``"output"`` (for a
        bag: the sums over its files, and ``"files"``).
    """
    src = Path(src)
    if src.is_dir():
        return _recover_bag(src, Path(dst) if dst is not None else
                            src.with_name(f'{src.name}_recovered'))
    out = Path(dst) if dst is not None else src.with_name(f'{src.stem}.recovered.mcap')
    result = recover_mcap(src, out)
    result['output'] = str(out)
    return result


def recording_files(path: str | os.PathLike) -> list[Path]:
    """Return the MCAP files of a recording: a bag's, a loose file, or its numbered splits."""
    p = Path(path)
    if p.is_dir() or p.is_file():
        return bag.mcap_files(p)
    return sorted(p.parent.glob(f'{p.stem}_[0-9][0-9][0-9]{p.suffix or ".mcap"}'),
                  key=bag.split_key)


def repair(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Make a crashed recording readable by every tool, in place; return what was repaired.

    Each file without its end (a recorder killed, a power cut) is rewritten complete, with
    every message that had reached the disk (:func:`road2track_core.io.recover`, checked
    by counting the new file's messages), and put in the old one's place; a bag's
    ``metadata.yaml`` is then rebuilt from its files. Complete files are not touched. The
    launcher (:mod:`road2track.bringup.launch`) calls this when a recorder dies.

    :returns: per repaired file ``{"file", "messages", "stopped_at"}``.
    :raises OSError: a file cannot be rewritten (a full disk): the crashed file stays as it
        was (the suite's readers still read it, ``record --recover`` later).
    """
    files = recording_files(path)
    repaired = []
    for f in files:
        if is_complete(f):
            continue
        tmp = f.with_name(f'.{f.name}.repairing')
        try:
            r = recover_mcap(f, tmp)
            kept = sum(1 for _ in iter_records(tmp, on_damage=None, log_time_order=False))
            if kept != r['messages']:
                raise OSError(f'{f}: the repaired copy holds {kept} of {r["messages"]} '
                              'messages; left as it was')
            os.replace(tmp, f)
        finally:
            tmp.unlink(missing_ok=True)
            Path(f'{tmp}.partial').unlink(missing_ok=True)
        fsync_dir(f.parent)
        repaired.append({'file': str(f), 'messages': r['messages'],
                         'stopped_at': r['stopped_at']})
    p = Path(path)
    if p.is_dir() and files and (repaired or not bag.is_bag(p)):
        bag.write_metadata(p, bag.metadata_from_files(p, files))
    return repaired


def _recover_bag(src: Path, out: Path) -> dict[str, Any]:
    files = bag.mcap_files(src)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f'{out}: exists and is not empty')
    out.mkdir(parents=True, exist_ok=True)
    total: dict[str, Any] = {'messages': 0, 'channels': 0, 'metadata': 0, 'complete': True,
                             'stopped_at': '', 'first_time_ns': None, 'last_time_ns': None}
    written = []
    for i, f in enumerate(files):
        dst = out / bag.file_name(out, i)
        r = recover_mcap(f, dst)
        written.append(dst)
        for k in ('messages', 'channels', 'metadata'):
            total[k] += r[k]
        total['complete'] = total['complete'] and r['complete']
        total['stopped_at'] = total['stopped_at'] or (r['stopped_at'] and f'{f.name}: '
                                                      f'{r["stopped_at"]}')
        for k, pick in (('first_time_ns', min), ('last_time_ns', max)):
            if r[k] is not None:
                total[k] = r[k] if total[k] is None else pick(total[k], r[k])
    bag.write_metadata(out, bag.metadata_from_files(out, written))
    total['output'] = str(out)
    total['files'] = [str(f) for f in written]
    return total
