"""Option types shared by the commands: checked by argparse, before any work starts.

``type=finite_float(0, 3600)`` refuses ``nan``, ``inf`` and values outside the range with a
one-line usage error (exit 2) that names the option's range; :func:`bounded_int` does the same
for integers, :func:`topic_pattern` compiles ``re:<regex>`` topic patterns.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import math
import re

#: The longest duration any command accepts [s]: 7 days.
MAX_DURATION_S = 7 * 24 * 3600.0
#: ``motion_sickness.filters.LOWPASS_DESIGNS``, the default first (not imported from there: that
#: would load scipy at every start of the command line).
LOWPASS_DESIGNS = ('equiripple', 'butterworth')


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    def num(x: float) -> str:
        return str(x) if isinstance(x, int) else f'{x:g}'

    parts = []
    if lo is not None:
        parts.append(f'{">" if lo_open else ">="} {num(lo)}')
    if hi is not None:
        parts.append(f'{"<" if hi_open else "<="} {num(hi)}')
    return ' and '.join(parts) if parts else 'finite'


def finite_float(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
                 hi_open: bool = False) -> Callable[[str], float]:
    """Return an argparse ``type`` for a finite number in ``[lo, hi]`` (open ends on request)."""
    want = _range_text(lo, hi, lo_open, hi_open)

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected a number {want}, got {text[:40]!r}') from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f'expected a finite number {want}, got {text!r}')
        if lo is not None and (value < lo or (lo_open and value == lo)):
            raise argparse.ArgumentTypeError(f'expected a number {want}, got {value:g}')
        if hi is not None and (value > hi or (hi_open and value == hi)):
            raise argparse.ArgumentTypeError(f'expected a number {want}, got {value:g}')
        return value

    parse.__name__ = 'number'  # argparse names the type in "invalid number value"
    return parse


def bounded_int(lo: int | None = None, hi: int | None = None) -> Callable[[str], int]:
    """Return an argparse ``type`` for an integer in ``[lo, hi]``."""
    want = _range_text(lo, hi, False, False).replace('finite', 'any')

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected an integer {want}, got {text[:40]!r}') from None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f'expected an integer {want}, got {value}')
        return value

    parse.__name__ = 'integer'
    return parse


def duration(lo: float = 0.0, *, lo_open: bool = False,
             hi: float = MAX_DURATION_S) -> Callable[[str], float]:
    """Return an argparse ``type`` for a finite duration in seconds, at most 7 days."""
    return finite_float(lo, hi, lo_open=lo_open)


def topic_pattern(text: str) -> str:
    """Check a topic option (``NAME`` or ``re:<regex>``): the regex must compile."""
    if text.startswith('re:'):
        try:
            re.compile(text[3:])
        except re.error as e:
            raise argparse.ArgumentTypeError(
                f'{text[:60]!r}: not a regular expression ({e})') from None
    return text


topic_pattern.__name__ = 'topic'


def add_lowpass_option(parser: argparse.ArgumentParser, text: str) -> None:
    """Add ``--lowpass [DESIGN]``: the paper's zero-phase low-pass, equiripple unless named."""
    parser.add_argument('--lowpass', nargs='?', const=LOWPASS_DESIGNS[0], default=None,
                        choices=LOWPASS_DESIGNS, metavar='DESIGN', help=text)
