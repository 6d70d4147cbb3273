"""The parameters-file generator and the profile check of :mod:`road2track_core.params`."""

import math

import pytest

from road2track_core import yamlio
from road2track_core.errors import ConfigError
from road2track_core.params import (
    Param,
    check_fields,
    check_profile,
    describe_range,
    out_of_range,
    render_sections,
    render_yaml,
    wrong_type,
    yaml_value,
)

ROWS = [
    Param('a.rate_hz', 20.0, 'a rate [Hz]', True, 1.0, 200.0),
    Param('a.count', 40, 'a count', True, 1, 1000),
    Param('a.tiny_s', 1e-06, 'a tiny time [s]; it reads back as a float, not a string', True,
          1e-07, 1.0),
    Param('a.flag', False, 'a flag that can change', False),
    Param('a.text', 'it\'s "quoted" \\d', 'a string with quotes and a backslash', True),
    Param('a.names', ['x', 'y'], 'a list of names', True),
    Param('a.unset', math.nan, 'NaN means not set', True),
    Param('a.long', 1.5, 'a description long enough to be wrapped over more than one comment '
          'line of the generated file, which is at most 99 characters wide', True),
]


def test_the_file_reads_back_as_the_defaults_with_their_types():
    text = render_yaml('demo_node', ROWS, ['demo_node --ros-args --params-file demo.yaml'])
    doc = yamlio.loads(text, 'demo.yaml')
    values = doc['/**']['ros__parameters']
    assert list(values) == [p.name for p in ROWS]
    for p in ROWS:
        got = values[p.name]
        assert type(got) is type(p.default), p.name
        assert got == p.default or (math.isnan(got) and math.isnan(p.default)), p.name
    assert max(len(line) for line in text.splitlines()) <= 99
    assert '#   range 1 to 200\n    a.rate_hz: 20.0' in text
    assert '#   changeable at run time\n    a.flag: false' in text
    assert '# demo_node parameters' in text.splitlines()[0]
    assert '#   demo_node --ros-args --params-file demo.yaml' in text


def test_values_a_file_cannot_hold_and_names_given_twice_are_refused():
    assert yaml_value(1e16) == '1.0e+16' and yaml_value(-math.inf) == '-.inf'
    with pytest.raises(TypeError, match='an empty list has no type'):
        yaml_value([])
    with pytest.raises(TypeError):
        yaml_value({'a': 1})
    with pytest.raises(ConfigError, match='demo: parameters declared twice: a.count'):
        render_yaml('demo', ROWS + [ROWS[1]])


def test_a_file_of_sections_reads_back_as_the_defaults_null_included():
    a = [Param('a.rate_hz', 20.0, 'a rate [Hz]', True, 1.0, 200.0),
         Param('a.cap', None, 'no cap when null', True, 0.5, None)]
    b = [Param('b.flag', True, 'a flag')]
    text = render_sections([('a', a), ('b', b)], ['a header'])
    assert text.startswith('# a header\na:\n  # a rate [Hz]\n  #   range 1 to 200\n')
    assert yamlio.loads(text) == {'a': {'rate_hz': 20.0, 'cap': None}, 'b': {'flag': True}}
    with pytest.raises(ConfigError, match='b: row a.rate_hz is not a key of the section'):
        render_sections([('b', a)])


def test_check_fields_names_the_row_as_its_label_says():
    class S:
        rate = 300.0

    rows = [Param('a.rate_hz', 20.0, 'a rate [Hz]', True, 1.0, 200.0, field='rate')]
    with pytest.raises(ConfigError, match=r'^rate \(parameter a\.rate_hz\): expected <= 200'):
        check_fields(S(), rows)
    with pytest.raises(ConfigError, match=r'^a\.rate_hz: expected <= 200, got 300 \(range 1 to '
                                          r'200\)$'):
        check_fields(S(), rows, label='{name}')


def test_the_profile_check():
    check_profile(ROWS, {'a.rate_hz': 50, 'a.names': ['z'], 'a.flag': True}, 'p.yaml')
    for values, why in (({'a.rate': 5.0}, r'a\.rate is not a parameter of the node \(did you '
                                          r'mean a\.rate_hz\?\)'),
                        ({'a.count': 2.5}, 'a.count: expected int, got 2.5'),
                        ({'a.count': True}, 'a.count: expected int, got True'),
                        ({'a.flag': 1}, 'a.flag: expected bool, got 1'),
                        ({'a.names': 'x'}, "a.names: expected a list, got 'x'"),
                        ({'a.names': [1]}, r'a\.names: expected a list of str, got \[1\]'),
                        ({'a.count': 0}, 'a.count: expected >= 1, got 0')):
        with pytest.raises(ConfigError, match=f'^p.yaml: {why}$'):
            check_profile(ROWS, values, 'p.yaml')
    assert wrong_type(ROWS[0], 3) is None


def test_bus_settings_check_the_bitrate_against_its_row():
    from road2track_core.can.errors import CanConfigError
    from road2track_core.can.transport import BITRATE_PARAM, BusSettings

    assert BusSettings().bitrate == BITRATE_PARAM.default
    with pytest.raises(CanConfigError, match=r'^bitrate \(parameter bus\.bitrate\): expected '
                                             r'>= 10000, got 9999 \(range 10000 to 8000000\)$'):
        BusSettings(bitrate=9999)
    with pytest.raises(CanConfigError, match=r"^bitrate .*: expected int, got '500000'$"):
        BusSettings(bitrate='500000')


def test_an_open_lower_limit_refuses_the_limit_itself_and_says_so():
    row = Param('weights.dax', 0.2, 'weight of the squared jerk', min_value=0.0,
                min_exclusive=True)
    assert out_of_range(row, 0.0) == 'expected > 0, got 0'
    assert out_of_range(row, -1) == 'expected > 0, got -1'
    assert out_of_range(row, 1e-9) is None
    assert describe_range(row) == '> 0'
    assert describe_range(Param('a', 1.0, '', min_value=0.0, max_value=5.0,
                                min_exclusive=True)) == '> 0, <= 5'
    closed = Param('weights.ax', 300.0, '', min_value=0.0)
    assert out_of_range(closed, 0.0) is None and describe_range(closed) == '>= 0'
