"""The metadata records a recording carries, and the one session and plan of a run (no rclpy).

Every file starts with the records the recorder was given: the session
(:data:`SESSION_RECORD`, :func:`session_record`), the node parameters
(:data:`PARAMETERS_RECORD`, :func:`flatten_parameters`) and the recorder's own settings
(:data:`RECORDER_RECORD`); it ends with ``road2track.recorder.end`` (the counters).
:class:`RunIdentity` refuses a second session or plan on the same graph.
"""

from __future__ import annotations

from collections.abc import Mapping
import datetime as _dt
from importlib.metadata import PackageNotFoundError, version
import json
from typing import Any

from recorder_node.errors import ConfigError
from road2track_core import SESSION_CONDITIONS

#: Metadata record with the session of the run (see the cross-package contract).
SESSION_RECORD = 'road2track.session'
#: Metadata record with the flattened node parameters of the run.
PARAMETERS_RECORD = 'road2track.parameters'
#: Metadata record with the recorder's own settings and end-of-file statistics.
RECORDER_RECORD = 'road2track.recorder'
#: Keys of the session record, in order.
SESSION_KEYS = ('participant_id', 'condition', 'session_number', 'run_id', 'planned_duration_s',
                'suite_version', 'start_time_utc')
#: Conditions the suite knows (others are accepted but reported as unusual by the report).
CONDITIONS = tuple(str(c) for c in SESSION_CONDITIONS)


def suite_version() -> str:
    """Return the installed road2track version (``0+unknown`` if not installed)."""
    try:
        return version('road2track')
    except PackageNotFoundError:
        return '0+unknown'


def utc_now_iso() -> str:
    """Return the current UTC time as ISO 8601 with a ``Z`` (second resolution)."""
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat().replace('+00:00', 'Z')


def session_record(participant_id: str = '', condition: str = '', session_number: int = 0,
                   run_id: str = '', planned_duration_s: float = 0.0,
                   start_time_utc: str | None = None) -> dict[str, str]:
    """Return the ``road2track.session`` metadata record (all values strings).

    :raises ConfigError: ``session_number`` or ``planned_duration_s`` is negative.
    """
    if int(session_number) < 0:
        raise ConfigError(f'session_number: expected >= 0, got {session_number}')
    if float(planned_duration_s) < 0:
        raise ConfigError(f'planned_duration_s: expected >= 0 s, got {planned_duration_s}')
    return {
        'participant_id': str(participant_id),
        'condition': str(condition),
        'session_number': str(int(session_number)),
        'run_id': str(run_id),
        'planned_duration_s': repr(float(planned_duration_s)),
        'suite_version': suite_version(),
        'start_time_utc': start_time_utc or utc_now_iso(),
    }


def flatten_parameters(params: Mapping[str, Any], prefix: str = '') -> dict[str, str]:
    """Return ``{prefix.name: str(value)}`` for nested dicts of parameters (lists as JSON)."""
    out: dict[str, str] = {}
    for key, value in params.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten_parameters(value, name))
        elif isinstance(value, (list, tuple)):
            out[name] = json.dumps(list(value))
        else:
            out[name] = str(value)
    return out


#: The fields that name a session; a ``session`` message that changes one is another session.
SESSION_IDENTITY = ('participant_id', 'condition', 'session_number', 'run_id')


class RunIdentity:
    """The one session and the one plan of a run; a second of either is refused.

    The first ``session`` message names the run's session (its identity fields, filled in as
    they come: an empty field may get a value later; its ``state`` changes freely), the first
    ``plan`` message its plan (by SHA-256). A message naming another session or another plan
    (a second run on the same graph) is refused: the recorder does not write it, and says why,
    so a bag never mixes two runs' sessions or plans.
    """

    def __init__(self) -> None:
        self.session: dict[str, Any] = {}
        self.plan: tuple[str, str] | None = None  # (sha256, plan_id)
        self.refused: list[str] = []

    def check_session(self, values: Mapping[str, Any]) -> str | None:
        """Return why a session message is refused (None: it is this run's session)."""
        for key in SESSION_IDENTITY:
            given, known = values.get(key), self.session.get(key)
            if given in ('', 0, None) or known in ('', 0, None) or given == known:
                continue
            ours = ' '.join(str(self.session.get(k, '')) for k in SESSION_IDENTITY)
            theirs = ' '.join(str(values.get(k, '')) for k in SESSION_IDENTITY)
            return self._refuse(f'a second session on the session topic ({theirs}; this run '
                                f'records {ours}): not recorded; is another run on this '
                                'ROS domain?')
        for key in SESSION_IDENTITY:
            if values.get(key) not in ('', 0, None):
                self.session[key] = values[key]
        return None

    def check_plan(self, sha256: str, plan_id: str) -> str | None:
        """Return why a plan message is refused (None: it is this run's plan)."""
        key = (sha256 or plan_id, plan_id)
        if self.plan is None:
            self.plan = key
            return None
        if key[0] == self.plan[0]:
            return None
        return self._refuse(f'a second plan on the plan topic ({plan_id}, sha256 '
                            f'{sha256[:12]}; this run records {self.plan[1]}, sha256 '
                            f'{self.plan[0][:12]}): not recorded; is another run on this ROS '
                            'domain?')

    def _refuse(self, text: str) -> str:
        self.refused.append(text)
        return text
