"""A scripted participant for demos and tests: answers prompts with a MISC rising with MSDV.

The participant's level is a step function of the accumulated motion-sickness dose value::

    level = clamp(floor((MSDV_total - onset_msdv) / msdv_per_level) + 1, 0, max_level)
            (0 below onset_msdv)

which only rises, as MSDV only accumulates. The participant answers a prompt ``answer_delay_s``
after it (or misses it with ``miss_probability``, seeded), and self-reports a rise between prompts
``self_report_delay_s`` after it happened. It knows no ROS: the demo feeds it ``msdv/state`` and
``misc/prompt`` and sends what :meth:`ScriptedParticipant.poll` returns to ``misc/submit``.

>>> p = ScriptedParticipant(PROFILES['medium'])
>>> p.observe_msdv(20.0, t_s=0.0)
2
>>> p.on_prompt(0, t_s=0.0)
True
>>> p.poll(t_s=1.0), p.poll(t_s=3.0)
([], [2])
"""

from collections.abc import Callable
from dataclasses import dataclass
import math
import random

from misc_logger_node.errors import ScriptError
from motion_sickness import MiscError, check_misc_value
from road2track_core import Param, check_fields

#: The limits of :class:`SusceptibilityProfile`'s answering fields (no node declares them; the
#: defaults are the dataclass's: ``test_scripted.py`` checks it). ``onset_msdv`` (``inf``
#: allowed), ``msdv_per_level`` (> 0) and ``max_level`` (a MISC value) are checked by hand.
PROFILE_PARAMS = (
    Param('answer_delay_s', 3.0, 'Time from the beep to the answer [s].', min_value=0.0,
          field='answer_delay_s'),
    Param('miss_probability', 0.0, 'Chance of not answering a prompt [0-1].', min_value=0.0,
          max_value=1.0, field='miss_probability'),
    Param('self_report', True, 'Report a rise between prompts.', field='self_report'),
    Param('self_report_delay_s', 8.0, 'Time from a rise to its self-report [s].',
          min_value=0.0, field='self_report_delay_s'),
)


@dataclass(frozen=True)
class SusceptibilityProfile:
    """How quickly a scripted participant gets sick, and how they answer.

    :param name: label.
    :param onset_msdv: MSDV_total below which the level is 0 [m/s^1.5]; ``inf`` = never sick.
    :param msdv_per_level: MSDV_total per further MISC level [m/s^1.5].
    :param max_level: highest level reported.
    :param answer_delay_s: time from the beep to the answer [s].
    :param miss_probability: chance of not answering a prompt (0-1).
    :param self_report: report a rise between prompts.
    :param self_report_delay_s: time from a rise to its self-report [s].
    """

    name: str
    onset_msdv: float
    msdv_per_level: float
    max_level: int = 10
    answer_delay_s: float = 3.0
    miss_probability: float = 0.0
    self_report: bool = True
    self_report_delay_s: float = 8.0

    def __post_init__(self) -> None:
        if not (self.onset_msdv >= 0.0):
            raise ScriptError(f'onset_msdv: expected >= 0 (inf = never), got {self.onset_msdv}')
        if not (math.isfinite(self.msdv_per_level) and self.msdv_per_level > 0.0):
            raise ScriptError(f'msdv_per_level: expected > 0, got {self.msdv_per_level}')
        try:
            check_misc_value(self.max_level, 'max_level')
        except MiscError as e:
            raise ScriptError(str(e)) from e
        check_fields(self, PROFILE_PARAMS, ScriptError)

    def level(self, msdv_total: float) -> int:
        """Return the MISC level at an accumulated ``msdv_total`` [m/s^1.5]."""
        if not math.isfinite(msdv_total) or msdv_total < 0.0:
            raise ScriptError(f'MSDV: expected a finite value >= 0, got {msdv_total}')
        if msdv_total < self.onset_msdv:
            return 0
        steps = math.floor((msdv_total - self.onset_msdv) / self.msdv_per_level) + 1
        return int(min(self.max_level, steps))


#: Example profiles. With a test-track ride accumulating MSDV_total ~30 m/s^1.5 in 25 min,
#: ``medium`` ends near MISC 3 (the paper's mean MISC_max was 2.3-2.7), ``high`` reaches the
#: stop level 6 before the end, ``none`` stays at 0.
PROFILES = {
    'none': SusceptibilityProfile('none', onset_msdv=math.inf, msdv_per_level=1.0),
    'low': SusceptibilityProfile('low', onset_msdv=12.0, msdv_per_level=15.0),
    'medium': SusceptibilityProfile('medium', onset_msdv=6.0, msdv_per_level=9.0),
    'high': SusceptibilityProfile('high', onset_msdv=2.0, msdv_per_level=4.5),
}


class ScriptedParticipant:
    """A participant answering MISC prompts from a :class:`SusceptibilityProfile`.

    :param profile: the profile.
    :param clock: returns the current time [s] when a call gives no ``t_s`` (any origin, the
        same for every call).
    :param seed: seeds the missed-prompt draws.
    """

    def __init__(self, profile: SusceptibilityProfile,
                 clock: Callable[[], float] | None = None, seed: int = 0) -> None:
        self.profile = profile
        self.clock = clock
        self._rng = random.Random(seed)
        self.msdv_total = 0.0
        self.level = profile.level(0.0)
        self.last_reported: int | None = None
        self._answers: list[float] = []          # due times of pending prompt answers
        self._rise_at: float | None = None        # time the level rose above last_reported
        self.missed: list[int] = []

    def _now(self, t_s: float | None) -> float:
        if t_s is not None:
            return float(t_s)
        if self.clock is None:
            raise ScriptError('no time given and no clock: pass t_s or a clock')
        return float(self.clock())

    def observe_msdv(self, msdv_total: float, t_s: float | None = None) -> int:
        """Take the accumulated MSDV_total (e.g. from ``msdv/state``); return the level."""
        t = self._now(t_s)
        self.msdv_total = max(self.msdv_total, float(msdv_total))
        level = self.profile.level(self.msdv_total)
        if level > self.level and self._rise_at is None:
            self._rise_at = t
        self.level = level
        return level

    def on_prompt(self, minute_index: int, t_s: float | None = None) -> bool:
        """Hear prompt ``minute_index``; return False if this participant misses it."""
        t = self._now(t_s)
        if self.profile.miss_probability > 0 and \
                self._rng.random() < self.profile.miss_probability:
            self.missed.append(minute_index)
            return False
        self._answers.append(t + self.profile.answer_delay_s)
        return True

    def poll(self, t_s: float | None = None) -> list[int]:
        """Return the ratings to enter now (answers that are due, a self-report of a rise)."""
        t = self._now(t_s)
        out: list[int] = []
        due = [a for a in self._answers if a <= t]
        if due:
            self._answers = [a for a in self._answers if a > t]
            out.append(self.level)
        elif (self.profile.self_report and self._rise_at is not None and not self._answers
              and self.last_reported is not None and self.level > self.last_reported
              and t >= self._rise_at + self.profile.self_report_delay_s):
            out.append(self.level)
        if out:
            self.last_reported = out[-1]
            self._rise_at = None
        return out
