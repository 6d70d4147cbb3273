import pytest
import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter

from road2track_core.params import Param
from road2track_ros.params import check_ranges, declare_all, descriptor

PARAMS = (
    Param('stream.lookahead_s', 8.0, 'plan time streamed ahead [s]', min_value=0.5,
          max_value=30.0),
    Param('stream.max_points', 40, 'points per cycle', min_value=1, max_value=200),
    Param('safety.max_speed_mps', 11.1, 'largest speed ever sent [m/s]', read_only=True),
    Param('topics', [], 'topics', type_hint=Parameter.Type.STRING_ARRAY),
)


@pytest.fixture
def make_node():
    nodes = []

    def make(*overrides):
        args = ['--ros-args']
        for o in overrides:
            args += ['-p', o]
        ctx = rclpy.Context()
        rclpy.init(args=args, context=ctx)
        node = rclpy.create_node('params_test', context=ctx)
        nodes.append((node, ctx))
        return node

    yield make
    for node, ctx in nodes:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_defaults_and_descriptors(make_node):
    node = make_node()
    values = declare_all(node, PARAMS)
    assert values == {'stream.lookahead_s': 8.0, 'stream.max_points': 40,
                      'safety.max_speed_mps': 11.1, 'topics': []}
    d = node.describe_parameter('stream.lookahead_s')
    assert d.description == 'plan time streamed ahead [s]'
    assert d.floating_point_range[0].from_value == 0.5
    assert d.floating_point_range[0].to_value == 30.0
    assert node.describe_parameter('stream.max_points').integer_range[0].to_value == 200
    assert node.describe_parameter('safety.max_speed_mps').read_only


def test_overrides_from_the_command_line(make_node):
    node = make_node('stream.lookahead_s:=4.0', 'topics:=[plan, abort]')
    values = declare_all(node, PARAMS)
    assert values['stream.lookahead_s'] == 4.0 and values['topics'] == ['plan', 'abort']


def test_out_of_range_override_is_refused(make_node):
    node = make_node('stream.lookahead_s:=99.0')
    with pytest.raises(InvalidParameterValueException):
        declare_all(node, PARAMS)


def test_check_ranges_refuses_read_only_and_out_of_range():
    by_name = {p.name: p for p in PARAMS}
    ro = check_ranges(by_name, [Parameter('safety.max_speed_mps', value=30.0)])
    assert not ro.successful and 'read-only' in ro.reason
    hi = check_ranges(by_name, [Parameter('stream.max_points', value=500)])
    assert not hi.successful and '<= 200' in hi.reason and '500' in hi.reason
    lo = check_ranges(by_name, [Parameter('stream.lookahead_s', value=0.1)])
    assert not lo.successful and '>= 0.5' in lo.reason
    ok = check_ranges(by_name, [Parameter('stream.lookahead_s', value=3.0)])
    assert ok.successful


def test_check_ranges_refuses_an_open_limit_and_nan_at_run_time():
    """The start-up check's rules at run time too: before, ``ros2 param set`` took NaN in any
    float (every comparison with it is false) and the limit of an open range."""
    import math

    rows = {p.name: p for p in (
        Param('weights.dax', 0.2, 'jerk weight', min_value=0.0, min_exclusive=True),
        Param('sim.x0_m', math.nan, 'NaN: not set'))}
    zero = check_ranges(rows, [Parameter('weights.dax', value=0.0)])
    assert not zero.successful and 'weights.dax: expected > 0, got 0' in zero.reason
    nan = check_ranges(rows, [Parameter('weights.dax', value=math.nan)])
    assert not nan.successful and 'finite' in nan.reason
    assert check_ranges(rows, [Parameter('weights.dax', value=1e-6)]).successful
    assert check_ranges(rows, [Parameter('sim.x0_m', value=math.nan)]).successful   # unset
    assert not check_ranges(rows, [Parameter('sim.x0_m', value=math.inf)]).successful


def test_range_on_a_bool_is_a_programming_error():
    with pytest.raises(TypeError, match='bool'):
        Param('x', True, 'flag', min_value=0)


def test_rows_are_the_one_source_of_the_settings_limits():
    from dataclasses import dataclass

    from road2track_core.errors import ConfigError
    from road2track_core.params import check_fields, out_of_range, settings_kwargs

    rows = (Param('stream.lookahead_s', 8.0, 'plan time streamed ahead [s]', min_value=0.5,
                  max_value=30.0, field='lookahead_s'),
            Param('stream.max_points', 40, 'points per cycle', min_value=1, max_value=200,
                  field='max_points'),
            Param('name', 'x', 'not a setting'))

    @dataclass(frozen=True)
    class Settings:
        lookahead_s: float = 8.0
        max_points: int = 40

        def __post_init__(self):
            check_fields(self, rows)

    assert settings_kwargs(rows, {'stream.lookahead_s': 2, 'stream.max_points': 7.0,
                                  'name': 'y'}) == {'lookahead_s': 2.0, 'max_points': 7}
    assert type(settings_kwargs(rows, {'stream.lookahead_s': 2, 'stream.max_points': 7,
                                       'name': ''})['lookahead_s']) is float
    Settings(0.5, 200)
    with pytest.raises(ConfigError, match=r'^lookahead_s \(parameter stream.lookahead_s\): '
                                          r'expected >= 0.5, got 0.1 \(range 0.5 to 30\)$'):
        Settings(lookahead_s=0.1)
    with pytest.raises(ConfigError, match=r"^max_points \(parameter stream.max_points\): "
                                          r"expected int, got '7'$"):
        Settings(max_points='7')
    with pytest.raises(ConfigError, match='max_points .* expected <= 200, got 201'):
        Settings(max_points=201)
    with pytest.raises(ConfigError, match='expected a finite number, got nan'):
        Settings(lookahead_s=float('nan'))
    assert out_of_range(rows[2], 'anything') is None and out_of_range(rows[1], True) is None
    # the same row's range is what ROS enforces on the declaration
    d = descriptor(rows[0])
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (
        0.5, 30.0)


def test_rows_need_no_rclpy():
    import subprocess
    import sys

    code = ('import sys; from road2track_core.params import Param, check_fields; '
            'Param("a", 1, "a"); print("rclpy" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == 'False'
