import math
from pathlib import Path

import pytest

from mpc_planner_node.config import (
    CONFIG_ROWS,
    ConfigError,
    PlannerConfig,
    load_config,
    render_config_yaml,
)

PKG = Path(__file__).resolve().parents[1]


def test_defaults_are_the_papers_values():
    c = PlannerConfig()
    assert (c.track.length_x_m, c.track.width_y_m) == (175.0, 70.0)
    w = c.weights
    assert (w.ax, w.ay, w.x, w.y, w.ddelta, w.dax) == (300, 500, 0.05, 0.25, 0.2, 0.2)
    b = c.bounds
    assert (b.vx_min_mps, b.vx_max_mps, b.delta_max_deg) == (1.0, 11.1, 20.0)
    assert (b.ax_min_mps2, b.ax_max_mps2) == (-4.1, 2.5)
    assert (b.ddelta_max_degps, b.dax_min_mps3, b.dax_max_mps3) == (14.4, -4.1, 2.3)
    assert c.mpc.x_init == (15, 65, 2, 0, 0, 0, 0, 0)
    assert (c.mpc.horizon, c.mpc.ts_s) == (90, 0.1)


def test_bundled_yaml_is_the_defaults_and_round_trips(tmp_path):
    assert load_config(PKG / 'config' / 'planner.yaml') == PlannerConfig()
    c = PlannerConfig.from_dict({'track': {'margin_m': 2.0}, 'weights': {'ay': 800}})
    f = tmp_path / 'c.yaml'
    f.write_text(c.to_yaml())
    assert load_config(f) == c
    assert load_config(f).weights.ay == 800 and load_config(f).weights.ax == 300


def test_the_dataclass_defaults_are_the_rows_defaults():
    defaults = PlannerConfig().to_dict()
    for section, rows in CONFIG_ROWS:
        keys = sorted(f'{section}.{key}' for key in defaults[section])
        assert sorted(row.name for row in rows) == keys
        for row in rows:
            assert row.field == row.name.partition('.')[2]
            assert defaults[section][row.field] == row.default, row.name
            assert type(defaults[section][row.field]) is type(row.default), row.name


def test_the_bundled_yaml_is_generated_from_the_rows():
    assert (PKG / 'config' / 'planner.yaml').read_text(encoding='utf-8') == render_config_yaml()


@pytest.mark.parametrize('data, match', [
    ({'track': {'length_x_m': 0.0}}, r'^track\.length_x_m: expected > 0, got 0$'),
    ({'weights': {'ddelta': 0.0}}, r'^weights\.ddelta: expected > 0, got 0$'),
    ({'weights': {'dax': -0.1}}, r'^weights\.dax: expected > 0, got -0\.1$'),
    ({'track': {'margin_m': -1.0}}, r'^track\.margin_m: expected >= 0, got -1$'),
    ({'weights': {'ay': -1}}, r'^weights\.ay: expected >= 0, got -1$'),
    ({'bounds': {'vx_max_mps': float('nan')}}, r'^bounds\.vx_max_mps: expected a finite number'),
    ({'mpc': {'ts_s': 2.0}}, r'^mpc\.ts_s: expected <= 1, got 2 \(range 0\.005 to 1\)$'),
    ({'mpc': {'horizon': 4}}, r'^mpc\.horizon: expected >= 5, got 4 \(range 5 to 300\)'),
    ({'mpc': {'horizon': 90.0}}, r'^mpc\.horizon: expected int, got 90\.0$'),
    ({'mpc': {'x_init': [15, 65, 2, 0, 0, 0, 0, True]}}, r'^mpc\.x_init: expected a list of '),
    ({'standstill': {'min_duration_s': 0}}, r'^standstill\.min_duration_s: expected > 0'),
    ({'standstill': {'enabled': 1}}, r'^standstill\.enabled: expected bool, got 1$'),
    ({'reference': {'drift_highpass_hz': 0.3}}, r'^reference\.drift_highpass_hz: expected <= '
                                                r'0\.2, got 0\.3'),
    ({'reference': {'dose_ay_max_mps2': 0.4}}, r'^reference\.dose_ay_max_mps2: expected >= 0\.5'),
    ({'reference': {'dose_ay_max_mps2': 'high'}}, r'^reference\.dose_ay_max_mps2: expected '
                                                  r'float'),
    ({'solver': {'norm4_cap': 1.0}}, r'^solver\.norm4_cap: expected <= 0\.9999, got 1'),
    ({'solver': {'terminal_radius_m': -1}}, r'^solver\.terminal_radius_m: expected >= 0'),
    ({'solver': {'compile': 'yes'}}, r"^solver\.compile: expected bool, got 'yes'$"),
])
def test_a_value_outside_its_row_is_refused_naming_the_key_and_the_limit(data, match):
    with pytest.raises(ConfigError, match=match):
        PlannerConfig.from_dict(data)


def test_numbers_are_stored_as_floats_and_nulls_stay_null():
    c = PlannerConfig.from_dict({'weights': {'ay': 800}, 'solver': {'terminal_radius_m': 16},
                                 'mpc': {'x_init': [15, 65, 2, 0, 0, 0, 0, 0]}})
    assert type(c.weights.ay) is float and type(c.solver.terminal_radius_m) is float
    assert all(type(v) is float for v in c.mpc.x_init)
    assert PlannerConfig().reference.dose_ay_max_mps2 is None
    assert PlannerConfig.from_dict({'mpc': {'prediction_substeps': 6}}).mpc.prediction_substeps \
        == 6


def test_sections_under_planner_key(tmp_path):
    f = tmp_path / 'c.yaml'
    f.write_text('planner:\n  mpc:\n    horizon: 40\n')
    assert load_config(f).mpc.horizon == 40


@pytest.mark.parametrize('data, match', [
    ({'track': {'width_y_m': 12.0}}, 'too small'),
    ({'mpc': {'x_init': [-3, 65, 2, 0, 0, 0, 0, 0]}}, 'outside the track'),
    ({'mpc': {'x_init': [15, 69.5, 2, 0, 0, 0, 0, 0]}}, 'outside the track'),
    ({'mpc': {'x_init': [15, 65, 0.5, 0, 0, 0, 0, 0]}}, 'initial speed'),
    ({'mpc': {'x_init': [15, 65, 2]}}, 'x_init'),
    ({'bounds': {'vx_min_mps': 12.0}}, 'vx_min_mps'),
    ({'weights': {'ddelta': 0.0}}, 'ddelta'),
    ({'weights': {'ax': 'lots'}}, 'weights.ax'),
    ({'solver': {'method': 'forces'}}, 'solver.method'),
    ({'solver': {'qp_solver': 'gurobi'}}, 'qp_solver'),
    ({'mpc': {'horizon': 0}}, 'horizon'),
    ({'trak': {}}, 'unknown section'),
    ({'track': {'lenght_x_m': 100}}, 'unknown key'),
])
def test_bad_configs_name_the_problem(data, match):
    with pytest.raises(ConfigError, match=match):
        PlannerConfig.from_dict(data)


def test_bad_yaml_file(tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_text('track: [1, 2\n')
    with pytest.raises(ConfigError, match='YAML'):
        load_config(f)
    with pytest.raises(FileNotFoundError):
        load_config(tmp_path / 'missing.yaml')


def test_minimum_track_follows_the_turning_radius():
    """An area must hold two turning circles side by side (4 R + 2 margin across)."""
    r = 1.25 * 2.63 / math.tan(math.radians(20))
    need = 2 * 1.0 + 4 * r
    PlannerConfig.from_dict({'track': {'width_y_m': need + 0.2},
                             'mpc': {'x_init': [15, need / 2, 2, 0, 0, 0, 0, 0]}})
    with pytest.raises(ConfigError, match='too small to hold a drive'):
        PlannerConfig.from_dict({'track': {'width_y_m': need - 0.5},
                                 'mpc': {'x_init': [15, need / 2, 2, 0, 0, 0, 0, 0]}})
    with pytest.raises(ConfigError, match='too small'):
        PlannerConfig.from_dict({'track': {'width_y_m': 12.0}})


def test_two_bounds_sections_are_refused_with_the_line(tmp_path):
    # PyYAML kept the second section only: vx_max_mps 5.0 was dropped and the plan reached 8 m/s
    f = tmp_path / 'c.yaml'
    f.write_text('bounds:\n  vx_max_mps: 5.0\nmpc:\n  horizon: 90\nbounds:\n'
                 '  ax_max_mps2: 2.0\n')
    with pytest.raises(ConfigError, match=rf"{f}:5: duplicate key 'bounds' \(first at line 1\)"):
        load_config(f)
    f.write_text('bounds:\n  vx_max_mps: 5.0\n  vx_max_mps: 8.0\n')
    with pytest.raises(ConfigError, match=r"c.yaml:3: duplicate key 'vx_max_mps'"):
        load_config(f)
    f.write_text('bounds:\n  vx_max_mps: 5.0\n  ax_max_mps2: 2.0\n')   # the fixed file
    assert load_config(f).bounds.vx_max_mps == 5.0


@pytest.mark.parametrize('mpc, match', [
    ({'horizon': 900}, 'mpc.horizon: expected <= 300, got 900'),            # steps for seconds
    ({'horizon': 100000}, 'mpc.horizon: expected <= 300'),                   # asked for 5.8 TiB
    ({'substeps': 100000}, 'mpc.substeps: expected <= 100'),                # never ended
    ({'prediction_substeps': 10**6}, 'mpc.prediction_substeps: expected <= 100'),
    ({'horizon': 300, 'ts_s': 0.2}, 'look 60 s ahead; expected at most 30 s'),
])
def test_sizes_have_an_upper_bound_checked_before_anything_is_built(mpc, match, tmp_path):
    import tracemalloc

    f = tmp_path / 'c.yaml'
    f.write_text('mpc:\n' + ''.join(f'  {k}: {v}\n' for k, v in mpc.items()))
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError, match=match):
            load_config(f)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 5e6   # refused from the numbers, nothing sized by them allocated


@pytest.mark.parametrize('solver, match', [
    ({'init_iterations': 10**6}, 'solver.init_iterations: expected <= 1000'),
    ({'ipopt_max_iter': 10**7}, 'solver.ipopt_max_iter: expected <= 10000'),
])
def test_iteration_counts_are_bounded(solver, match):
    with pytest.raises(ConfigError, match=match):
        PlannerConfig.from_dict({'solver': solver})


def test_largest_sizes_still_configure():
    c = PlannerConfig.from_dict({'mpc': {'horizon': 300, 'substeps': 100}})
    assert (c.mpc.horizon, c.mpc.substeps) == (300, 100)
