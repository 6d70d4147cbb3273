"""One source of truth per parameter: a node declares the very rows its core's settings check.

For the recorder and the CAN bridge the rows live beside the core's settings dataclass; the node's
declaration includes them unchanged, and the settings refuse a value outside a row's range with
a message naming both the field and the parameter (no second, hand-written range check).
"""

import pytest

from road2track_ros.errors import ConfigError


def test_recorder_declares_the_rows_its_settings_check(tmp_path):
    from road2track import recorder as core
    from road2track import recorder_node

    declared = {p.name: p for p in recorder_node.PARAMS}
    for row in core.SETTINGS_PARAMS:
        assert declared[row.name] is row
        assert row.field in core.RecorderSettings.__dataclass_fields__
    for row in core.SETTINGS_PARAMS:
        if row.min_value is None:
            continue
        below = row.min_value - (1 if isinstance(row.default, int) else 0.01)
        with pytest.raises(core.ConfigError, match=rf'{row.field} \(parameter {row.name}\)'):
            core.RecorderSettings(output=str(tmp_path / 'x.mcap'), **{row.field: below})
    # a relation between values stays the settings' own check
    with pytest.raises(ConfigError, match='queue_max_messages'):
        core.RecorderSettings(output=str(tmp_path / 'x.mcap'), queue_warn_messages=10,
                              queue_max_messages=5)
