"""The vocabulary Enums equal the message constants and format as the plain values."""

import json
import re

import pytest

from road2track_core.vocabulary import (
    AXIS_FIELDS,
    FIELD_AXES,
    REPORT_CONDITIONS,
    SESSION_CONDITIONS,
    AbortSource,
    Axis,
    Condition,
    MiscSource,
)


def _constants(msg_class, prefix):
    return {k[len(prefix):]: getattr(msg_class, k) for k in dir(msg_class)
            if k.startswith(prefix) and k.isupper()}


def test_abort_sources_are_the_abort_message_constants():
    from road2track_interfaces.msg import Abort

    assert {m.name: m.value for m in AbortSource} == _constants(Abort, 'SOURCE_')


def test_misc_sources_are_the_rating_message_constants():
    from road2track_interfaces.msg import MiscRating

    assert {m.name: m.value for m in MiscSource} == _constants(MiscRating, 'SOURCE_')


def test_abort_descriptions_are_the_message_comments():
    from road2track_core.io import message_definition

    text = message_definition('road2track_interfaces/msg/Abort')
    comments = dict(re.findall(r'SOURCE_(\w+)=\d+\s*#\s*(.+)', text))
    assert set(comments) == {m.name for m in AbortSource}
    # the report's wording is the message comment, shortened where the comment says more
    assert AbortSource.MISC.description == comments['MISC'].strip()
    assert AbortSource.BRIDGE.description == comments['BRIDGE'].strip()


def test_axes_are_the_msdv_axes_and_each_has_its_vehicle_state_field():
    from motion_sickness.msdv import AXES
    from road2track_interfaces.msg import VehicleState

    assert tuple(Axis) == AXES
    fields = VehicleState.get_fields_and_field_types()
    assert all(f in fields and fields[f] == 'double' for f in AXIS_FIELDS.values())
    assert FIELD_AXES['yaw_rate_radps'] is Axis.YAW and len(FIELD_AXES) == 6


def test_members_format_and_serialise_as_the_plain_values():
    assert f'{Condition.ON_ROAD}' == 'on-road' and str(Condition.TEST_TRACK) == 'test-track'
    assert json.dumps([Condition.GENERATED, AbortSource.BRIDGE]) == '["generated", 2]'
    assert f'{AbortSource.OPERATOR}' == '3' and AbortSource.MISC == 0
    assert ','.join(SESSION_CONDITIONS) == 'on-road,test-track,generated'
    assert ','.join(REPORT_CONDITIONS) == 'generated,test-track,on-road'
    assert Condition('test-track') is Condition.TEST_TRACK


@pytest.mark.parametrize('value, label, description', [
    (0, 'MISC', 'MISC reached the stop level'), (1, 'stop key', 'stop key / participant asked'),
    (2, 'bridge', 'bus or plan lost'), (3, 'operator', 'operator'), (9, 'source 9', 'source 9'),
])
def test_labels_and_descriptions_of_any_value(value, label, description):
    assert AbortSource.label_of(value) == label
    assert AbortSource.description_of(value) == description


def test_abort_source_keys_round_trip():
    # the MISC log writes a source by key; the Abort message carries the value
    assert [m.key for m in AbortSource] == ['misc', 'stop_key', 'bridge', 'operator']
    assert all(AbortSource.from_key(m.key) is m for m in AbortSource)
    assert AbortSource.from_key('nobody', AbortSource.OPERATOR) is AbortSource.OPERATOR
    with pytest.raises(ValueError, match="abort source 'nobody': expected one of misc"):
        AbortSource.from_key('nobody')
