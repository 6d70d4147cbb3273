"""One source of truth per parameter: a node declares the very rows its core's settings check.

For the recorder and the CAN bridge the rows live beside the core's settings dataclass; the node's
declaration includes them unchanged, and the settings refuse a value outside a row's range with
a message naming both the field and the parameter (no second, hand-written range check).
"""

import pytest

from road2track_core.errors import ConfigError


def test_recorder_declares_the_rows_its_settings_check(tmp_path):
    from recorder_node import node as recorder_node
    from recorder_node import recorder as core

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


def test_bridge_declares_the_rows_its_settings_check():
    from can_bridge_node import bridge, node
    from can_bridge_node.errors import ConfigError as BridgeConfigError

    declared = {p.name: p for p in node.PARAMS}
    for rows, cls in ((bridge.STREAM_PARAMS, bridge.StreamSettings),
                      (bridge.SUPERVISION_PARAMS, bridge.BridgeSettings)):
        for row in rows:
            assert declared[row.name] is row
            assert row.field in cls.__dataclass_fields__
            for bad in (row.min_value - 1e-3, row.max_value + 1):
                with pytest.raises(BridgeConfigError,
                                   match=rf'{row.field} \(parameter {row.name}\)'):
                    cls(**{row.field: type(row.default)(bad) if bad > 0 else bad})
    # the node maps its declared values through the same rows
    values = {p.name: p.default for p in node.PARAMS}
    values.update({'stream.lookahead_s': 3.0, 'supervision.bus_silence_s': 1.5,
                   'plan.allow_unverified': True})
    s = node.settings_from_params(values)
    assert (s.stream.lookahead_s, s.bus_silence_s) == (3.0, 1.5)


NODE_MODULES = ['can_bridge_node.node', 'experimenter_relay_node.node', 'misc_logger_node.node',
                'misc_logger_node.participant_node', 'mpc_planner_node.node',
                'msdv_monitor_node.node', 'vehicle_sim_node.node', 'vehicle_sim_node.clock_node',
                'recorder_node.node', 'recorder_node.player_node']


@pytest.mark.parametrize('module', NODE_MODULES)
def test_every_size_and_count_has_an_upper_bound(module):
    # a size without a bound was refused only by the allocation (or never)
    import importlib

    rows = importlib.import_module(module).PARAMS
    unbounded = [p.name for p in rows if isinstance(p.default, int)
                 and not isinstance(p.default, bool) and p.max_value is None
                 and not p.name.endswith('seed')]
    assert not unbounded, f'{module}: integer parameters without max_value: {unbounded}'
