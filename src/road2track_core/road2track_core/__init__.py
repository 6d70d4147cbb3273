"""road2track_core: what several road2track packages share, in plain Python (no rclpy, no nodes).

Node packages depend on this library and never on each other's internals; the import graph is
checked by ``test/test_import_graph.py``.

The face names the plain core every package shares: the errors, the plan type, parameter
rows, status levels, the vocabulary and the message-shortening helper; other packages import
these from here (``test/test_house_api.py``).  The CAN layer (:mod:`road2track_core.can`:
cantools, python-can) and the file I/O (:mod:`road2track_core.io`: mcap) have faces of their
own, and the vehicle model (:mod:`road2track_core.vehicle`), the test area
(:mod:`road2track_core.area`: shapely) and ``yamlio`` are imported by module, so that importing
the library does not load them.
"""

from road2track_core.errors import AreaError, ConfigError, Error, PlanError, VehicleParamError
from road2track_core.params import (
    Param,
    check_fields,
    out_of_range,
    render_sections,
    settings_kwargs,
)
from road2track_core.plan import TrackPlan, parse_sha256, plan_from_points, plan_to_msg_dict
from road2track_core.status import Level, Status, status_name
from road2track_core.text import file_value, shorten
from road2track_core.vocabulary import (
    AXIS_FIELDS,
    FIELD_AXES,
    PAIRED_CONDITIONS,
    REPORT_CONDITIONS,
    SESSION_CONDITIONS,
    AbortSource,
    Axis,
    Condition,
    EventLevel,
    MiscSource,
)

__all__ = [
    'AXIS_FIELDS', 'FIELD_AXES', 'PAIRED_CONDITIONS', 'REPORT_CONDITIONS', 'SESSION_CONDITIONS',
    'AbortSource', 'AreaError', 'Axis', 'Condition', 'ConfigError', 'Error', 'EventLevel', 'Level',
    'MiscSource', 'Param', 'PlanError', 'Status', 'TrackPlan', 'VehicleParamError', 'check_fields',
    'out_of_range', 'parse_sha256', 'plan_from_points', 'plan_to_msg_dict', 'render_sections',
    'settings_kwargs', 'shorten', 'file_value', 'status_name',
]
