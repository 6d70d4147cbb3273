"""The paper's MISC rules: the per-minute series of a run and its summary (pure Python).

The participant states a MISC level (Motion Illness Symptoms Classification, integers 0-10) when a
beep sounds at the start of the run and then every minute, and self-reports changes in between.
The paper (section "Experimental design") turns these ratings into one value per minute:

* "If no measurement has been recorded in a minute, the last MISC rating before that recorded
  was used."
* "MISC ratings are filled at the level of the last rating per trial for the remaining
  measurement increments until the end of the ride."

This module states those rules precisely, so that the logger, the report and anybody re-analysing
an MCAP file get the same numbers.

Definitions
-----------
*Prompt k* (k = 0, 1, ...) is the k-th beep. Its time ``p_k`` is the run time the logger issued it
(``MiscPrompt.run_time_s``) or, where no prompt time is given, the nominal ``k * period_s``.
Minute 0 is the prompt at the start of the run. Prompts the logger could only issue late (after a
stalled clock) may share one time; the window of all but the last of them is then empty.

*The answer to prompt k* is the **last** rating whose run time lies in the prompt window
``[p_k, min(p_k + window_s, p_(k+1))]`` (the last, so that an experimenter who corrects a typo
within the window is taken at the correction).

*The rating of minute k*, for a prompt issued before the end of the run (``p_k <= end_s``), is

1. the answer to prompt k (source ``prompt``); else
2. the last rating at or before ``p_k`` (source ``self_report`` if that rating was entered after
   the previous minute's value was decided and so is used here for the first time, ``carried``
   if it is the value of an earlier minute carried forward); else
3. nothing (source ``missing``, value ``None``): no rating exists yet, and none is invented.

For a prompt after the end of the run (``p_k > end_s``, which happens when the run was terminated)
the rating of minute k is the last rating at or before ``end_s`` (source ``filled``, or
``missing`` if the run had no rating at all).

The series has minutes ``0 .. N`` with ``N = floor(planned_duration_s / period_s)`` (26 values for
the paper's 25-minute ride), extended if the run itself lasted longer and issued more prompts.

*MISC_max* is the highest rating entered during the run (answers and self-reports; a self-report
between prompts counts even when the next answer is lower); *time to MISC_max* is the run time of
the first rating with that value. The summary also gives the series maximum and the first minute
at which the series reaches it, which is what a per-minute analysis sees.
"""

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
import math
from typing import Any

from motion_sickness.errors import InputError
from road2track_core import Param, check_fields

#: Lowest and highest MISC level.
MISC_MIN = 0
MISC_MAX = 10

#: Sources of a per-minute value (the ``source`` column of the series CSV).
SOURCE_PROMPT = 'prompt'
SOURCE_SELF_REPORT = 'self_report'
SOURCE_CARRIED = 'carried'
SOURCE_FILLED = 'filled'
SOURCE_MISSING = 'missing'
SERIES_SOURCES = (SOURCE_PROMPT, SOURCE_SELF_REPORT, SOURCE_CARRIED, SOURCE_FILLED,
                  SOURCE_MISSING)

#: How a run ended (``end_reason``) and the outcome each reason implies.
END_PLANNED_DURATION = 'planned_duration'   # the planned ride was completed
END_STOP_LEVEL = 'misc_stop_level'          # a rating reached the stop level (default MISC 6)
END_STOP_KEY = 'stop_key'                   # the participant asked to stop / experimenter's key
END_ABORT = 'abort'                         # an abort from elsewhere (bus lost, operator)
END_SHUTDOWN = 'shutdown'                   # the logger was shut down before the planned end
OUTCOME_COMPLETED = 'completed'
OUTCOME_TERMINATED = 'terminated'
OUTCOME_INCOMPLETE = 'incomplete'
OUTCOME_OF_END_REASON = {
    END_PLANNED_DURATION: OUTCOME_COMPLETED,
    END_STOP_LEVEL: OUTCOME_TERMINATED,
    END_STOP_KEY: OUTCOME_TERMINATED,
    END_ABORT: OUTCOME_TERMINATED,
    END_SHUTDOWN: OUTCOME_INCOMPLETE,
}

_EPS = 1e-9
_MAX_MINUTES = 100_000


class MiscError(InputError):
    """Bad input to the MISC rules (a rating outside 0-10, a time out of order, ...)."""


def check_misc_value(value: Any, what: str = 'MISC rating') -> int:
    """Return ``value`` as an int if it is a MISC level 0-10.

    :raises MiscError: ``value`` is not an integer in 0..10 (bools and 3.5 are refused).
    """
    if isinstance(value, bool):
        raise MiscError(f'{what}: expected an integer 0-10, got {value!r}')
    if isinstance(value, float):
        if not value.is_integer():
            raise MiscError(f'{what}: expected an integer 0-10, got {value!r}')
        value = int(value)
    try:
        ivalue = int(value)
    except (TypeError, ValueError) as e:
        raise MiscError(f'{what}: expected an integer 0-10, got {value!r}') from e
    if ivalue != value or not MISC_MIN <= ivalue <= MISC_MAX:
        raise MiscError(f'{what}: expected an integer 0-10, got {value!r}')
    return ivalue


def _check_time(t: Any, what: str) -> float:
    try:
        ft = float(t)
    except (TypeError, ValueError) as e:
        raise MiscError(f'{what}: expected a time in seconds, got {t!r}') from e
    if not math.isfinite(ft) or ft < 0.0:
        raise MiscError(f'{what}: expected a finite run time >= 0 s, got {t!r}')
    return ft


def check_run_time(t: Any, what: str = 'run time') -> float:
    """Return ``t`` as a float if it is a finite run time >= 0 s (an event line's time).

    :raises MiscError: not a number, not finite, or negative (bools are refused).
    """
    if isinstance(t, bool):
        raise MiscError(f'{what}: expected a time in seconds, got {t!r}')
    return _check_time(t, what)


@dataclass(frozen=True)
class Rating:
    """One entered MISC rating.

    :param t_s: run time of the rating [s] (0 = start of the run).
    :param value: MISC level 0-10.
    :param channel: where it was entered (``keyboard``, ``keypad``, ``service``); informative.
    """

    t_s: float
    value: int
    channel: str = ''

    def __post_init__(self) -> None:
        object.__setattr__(self, 't_s', _check_time(self.t_s, 'rating time'))
        object.__setattr__(self, 'value', check_misc_value(self.value))

    @classmethod
    def from_msg(cls, msg: Any) -> 'Rating':
        """Build from a ``MiscRating`` message (an object or a dict; ``frame_id`` = channel)."""
        get = msg.get if isinstance(msg, dict) else (lambda k, d=None: getattr(msg, k, d))
        header = get('header')
        if isinstance(header, dict):
            channel = header.get('frame_id', '')
        else:
            channel = getattr(header, 'frame_id', '') if header is not None else ''
        return cls(t_s=get('run_time_s'), value=get('value'), channel=channel or '')


#: The protocol's timing and stop rule as parameter rows: the MISC logger declares them,
#: :class:`SeriesConfig` checks its fields against them.
SERIES_PARAMS = (
    Param('prompt.period_s', 60.0, 'Time between MISC prompts [s].', read_only=True,
          min_value=1.0, max_value=3600.0, field='period_s'),
    Param('prompt.window_s', 20.0, 'A rating within this time after a prompt answers it [s] '
          '(< prompt.period_s).', read_only=True, min_value=0.1, max_value=3600.0,
          field='window_s'),
    Param('stop.level', 6, 'A MISC rating at or above this level aborts and ends the run.',
          read_only=True, min_value=1, max_value=10, field='stop_level'),
)


@dataclass(frozen=True)
class SeriesConfig:
    """The protocol's timing: prompt period, window, planned duration and stop level.

    :param period_s: time between prompts [s] (paper: 60).
    :param window_s: a rating within this time after a prompt answers it [s]; < ``period_s``.
    :param planned_duration_s: planned length of the ride [s] (paper: about 25 min).
    :param stop_level: the run ends when a rating reaches this level (paper: 6).
    """

    period_s: float = 60.0
    window_s: float = 20.0
    planned_duration_s: float = 1500.0
    stop_level: int = 6

    def __post_init__(self) -> None:
        object.__setattr__(self, 'stop_level', check_misc_value(self.stop_level, 'stop_level'))
        check_fields(self, SERIES_PARAMS, MiscError)  # period_s, window_s, stop_level
        duration = self.planned_duration_s  # the session's own (0: not known)
        if isinstance(duration, bool) or not isinstance(duration, (int, float)) \
                or not math.isfinite(duration) or duration < 0.0:
            raise MiscError(f'planned_duration_s: expected a finite number of seconds >= 0, '
                            f'got {duration!r}')
        for name in ('period_s', 'window_s', 'planned_duration_s'):
            object.__setattr__(self, name, float(getattr(self, name)))
        if not self.window_s < self.period_s:
            raise MiscError(f'window_s: expected 0 < window_s < period_s ({self.period_s} s), '
                            f'got {self.window_s}')

    @property
    def planned_minutes(self) -> int:
        """Index of the last planned prompt (``floor(planned_duration_s / period_s)``)."""
        return int(math.floor(self.planned_duration_s / self.period_s + _EPS))

    def nominal_prompt_time(self, minute: int) -> float:
        """Return ``minute * period_s``."""
        return minute * self.period_s


@dataclass(frozen=True)
class MinuteValue:
    """The rating of one minute of the series.

    :param minute: minute index (0 = the prompt at the start of the run).
    :param prompt_time_s: run time of prompt ``minute`` [s] (issued or nominal).
    :param value: MISC level, or ``None`` for ``missing``.
    :param source: one of :data:`SERIES_SOURCES`.
    :param rating_time_s: run time of the rating the value comes from, or ``None``.
    """

    minute: int
    prompt_time_s: float
    value: int | None
    source: str
    rating_time_s: float | None


def _sorted_ratings(ratings: Iterable[Rating | tuple]) -> list[Rating]:
    out = []
    for i, r in enumerate(ratings):
        if not isinstance(r, Rating):
            try:
                t, v = r[0], r[1]
            except (TypeError, IndexError, KeyError) as e:
                raise MiscError(f'rating {i}: expected a Rating or (t_s, value), got {r!r}') from e
            r = Rating(t, v)
        out.append(r)
    # Stable: ratings at the same time keep their order of entry.
    return sorted(out, key=lambda r: r.t_s)


def _prompt_time_list(config: SeriesConfig, prompt_times: Sequence[float] | None,
                      end_s: float) -> list[float]:
    given = [] if prompt_times is None else [
        _check_time(p, f'prompt time {i}') for i, p in enumerate(prompt_times)]
    for i in range(1, len(given)):
        if given[i] < given[i - 1]:
            raise MiscError(f'prompt times must not decrease: prompt {i} at {given[i]} s is '
                            f'before prompt {i - 1} at {given[i - 1]} s')
    times = list(given)
    k = len(times)
    # Extend with nominal times to the planned end, and further while the run was still going.
    while True:
        nominal = max(config.nominal_prompt_time(k), times[-1] if times else 0.0)
        if k > config.planned_minutes and nominal > end_s + _EPS:
            break
        if k >= _MAX_MINUTES:
            raise MiscError(f'end of run at {end_s} s gives more than {_MAX_MINUTES} minutes of '
                            f'{config.period_s} s: is the time in seconds since the start?')
        times.append(nominal)
        k += 1
    return times


def minute_series(ratings: Iterable[Rating | tuple], end_s: float,
                  config: SeriesConfig | None = None,
                  prompt_times: Sequence[float] | None = None) -> list[MinuteValue]:
    """Return the per-minute MISC series of a run (rules in the module docstring).

    :param ratings: every rating entered in the run (:class:`Rating` or ``(t_s, value)``), in
        any order; ratings at equal times keep their order.
    :param end_s: run time at which the run ended [s] (completed or terminated).
    :param config: period, window and planned duration (default: the paper's).
    :param prompt_times: run times the prompts were actually issued [s], prompt 0 first;
        later minutes (and all, if ``None``) use the nominal ``k * period_s``.
    :returns: one :class:`MinuteValue` per minute 0..N.
    :raises MiscError: a rating outside 0-10 or after ``end_s``, prompt times not increasing.
    """
    config = config or SeriesConfig()
    end_s = _check_time(end_s, 'end of run')
    rs = _sorted_ratings(ratings)
    if rs and rs[-1].t_s > end_s + _EPS:
        raise MiscError(f'rating {rs[-1].value} at {rs[-1].t_s:.3f} s is after the end of the '
                        f'run at {end_s:.3f} s')
    times = _prompt_time_list(config, prompt_times, end_s)
    out: list[MinuteValue] = []
    used: set[int] = set()      # indices of ratings already the value of an earlier minute
    i_before = -1               # index of the last rating at or before the current prompt
    for k, p in enumerate(times):
        if p > end_s + _EPS:
            last = len(rs) - 1
            if last < 0:
                out.append(MinuteValue(k, p, None, SOURCE_MISSING, None))
            else:
                out.append(MinuteValue(k, p, rs[last].value, SOURCE_FILLED, rs[last].t_s))
            continue
        while i_before + 1 < len(rs) and rs[i_before + 1].t_s < p - _EPS:
            i_before += 1
        window_end = p + config.window_s
        if k + 1 < len(times):
            window_end = min(window_end, times[k + 1] - _EPS)
        answer = _last_in_window(rs, i_before + 1, window_end)
        if answer is not None:
            used.add(answer)
            out.append(MinuteValue(k, p, rs[answer].value, SOURCE_PROMPT, rs[answer].t_s))
        elif i_before >= 0:
            src = SOURCE_CARRIED if i_before in used else SOURCE_SELF_REPORT
            used.add(i_before)
            out.append(MinuteValue(k, p, rs[i_before].value, src, rs[i_before].t_s))
        else:
            out.append(MinuteValue(k, p, None, SOURCE_MISSING, None))
    return out


def _last_in_window(rs: Sequence[Rating], first: int, window_end: float) -> int | None:
    """Return the index of the last rating from ``first`` on at or before ``window_end``."""
    answer = None
    j = first
    while j < len(rs) and rs[j].t_s <= window_end + _EPS:
        answer = j
        j += 1
    return answer


def series_values(series: Sequence[MinuteValue]) -> list[float]:
    """Return the series' values as floats, ``nan`` for missing minutes (for numpy/pandas)."""
    return [math.nan if m.value is None else float(m.value) for m in series]


@dataclass(frozen=True)
class MiscSummary:
    """Summary of one run.

    :param misc_max: highest rating entered (``None`` if no rating).
    :param time_to_misc_max_s: run time of the first rating equal to ``misc_max`` [s].
    :param series_max: highest value of the per-minute series.
    :param minute_of_series_max: first minute at which the series reaches ``series_max``.
    :param n_ratings: ratings entered.
    :param n_prompts: prompts issued before the end of the run.
    :param n_prompts_answered: of those, answered within the window.
    :param ndrt_count: NDRT events counted (``None`` if not given).
    :param duration_s: run time at the end [s].
    :param planned_duration_s: planned ride length [s].
    :param end_reason: one of the ``END_*`` constants.
    :param outcome: ``completed``, ``terminated`` or ``incomplete``.
    :param reached_stop_level: ``misc_max >= stop_level``.
    """

    misc_max: int | None
    time_to_misc_max_s: float | None
    series_max: int | None
    minute_of_series_max: int | None
    n_ratings: int
    n_prompts: int
    n_prompts_answered: int
    ndrt_count: int | None
    duration_s: float
    planned_duration_s: float
    end_reason: str
    outcome: str
    reached_stop_level: bool

    @property
    def terminated(self) -> bool:
        """True if the run was ended by an abort (MISC stop level, stop key, abort topic)."""
        return self.outcome == OUTCOME_TERMINATED

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-ready dict (field names as above, plus ``terminated``)."""
        d = asdict(self)
        d['terminated'] = self.terminated
        return d


def outcome_of(end_reason: str) -> str:
    """Return the outcome (``completed``/``terminated``/``incomplete``) of an end reason.

    :raises MiscError: unknown end reason.
    """
    try:
        return OUTCOME_OF_END_REASON[end_reason]
    except KeyError as e:
        raise MiscError(f'end reason: expected one of {sorted(OUTCOME_OF_END_REASON)}, '
                        f'got {end_reason!r}') from e


def summarize(ratings: Iterable[Rating | tuple], series: Sequence[MinuteValue], end_s: float,
              end_reason: str, config: SeriesConfig | None = None,
              ndrt_count: int | None = None) -> MiscSummary:
    """Return the :class:`MiscSummary` of a run.

    :param ratings: every rating entered (as for :func:`minute_series`).
    :param series: the run's :func:`minute_series`.
    :param end_s: run time at the end [s].
    :param end_reason: why the run ended (``END_*``); decides the outcome.
    :param config: the protocol timing (for the planned duration and stop level).
    :param ndrt_count: NDRT events counted in the run.
    :raises MiscError: bad ratings, unknown end reason, negative NDRT count.
    """
    config = config or SeriesConfig()
    outcome = outcome_of(end_reason)
    end_s = _check_time(end_s, 'end of run')
    rs = _sorted_ratings(ratings)
    if ndrt_count is not None and (isinstance(ndrt_count, bool) or int(ndrt_count) != ndrt_count
                                   or ndrt_count < 0):
        raise MiscError(f'ndrt_count: expected an integer >= 0, got {ndrt_count!r}')
    misc_max = max((r.value for r in rs), default=None)
    t_max = next((r.t_s for r in rs if r.value == misc_max), None)
    values = [m.value for m in series if m.value is not None]
    series_max = max(values, default=None)
    minute_max = next((m.minute for m in series if m.value == series_max and
                       series_max is not None), None)
    in_run = [m for m in series if m.source != SOURCE_FILLED and m.prompt_time_s <= end_s + _EPS]
    return MiscSummary(
        misc_max=misc_max,
        time_to_misc_max_s=t_max,
        series_max=series_max,
        minute_of_series_max=minute_max,
        n_ratings=len(rs),
        n_prompts=len(in_run),
        n_prompts_answered=sum(1 for m in in_run if m.source == SOURCE_PROMPT),
        ndrt_count=None if ndrt_count is None else int(ndrt_count),
        duration_s=end_s,
        planned_duration_s=config.planned_duration_s,
        end_reason=end_reason,
        outcome=outcome,
        reached_stop_level=misc_max is not None and misc_max >= config.stop_level,
    )
