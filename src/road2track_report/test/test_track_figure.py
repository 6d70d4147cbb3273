"""The report's track figure: the generated case's path on its own test area."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np

from road2track_core.area import Area
from road2track_core.testing import circle_plan
from road2track_report.figures import track_path

ISLAND = Area([(0, 0), (150, 0), (150, 90), (0, 90)], [[(90, 35), (140, 35), (140, 55), (90, 55)]],
              name='island area')


def _analysis(plan):
    return SimpleNamespace(study=SimpleNamespace(plan=plan))   # the figure reads only the plan


def test_draws_the_plans_area_its_no_go_zone_margin_and_path():
    plan = replace(circle_plan(n=300, radius_m=15.0), area=ISLAND)
    fig = track_path(_analysis(plan))
    axis = fig.axes[0]
    lines = {ln.get_label(): ln for ln in axis.get_lines()}
    edge = np.column_stack(lines['area edge'].get_data())
    assert np.allclose(edge[:-1], ISLAND.outer) and np.allclose(edge[-1], edge[0])
    nogo = [p for p in axis.patches if p.get_label() == 'no-go zone']
    assert len(nogo) == 1 and nogo[0].get_hatch() == '//'
    assert np.allclose(nogo[0].get_xy()[:4], ISLAND.holes[0])
    margin = np.column_stack(lines['margin 1 m'].get_data())
    assert abs(ISLAND.edge_distance(margin[:, 0], margin[:, 1]) - 1.0).max() < 1e-6
    path = np.column_stack(lines['plan'].get_data())
    assert np.allclose(path, np.column_stack([plan.x_m, plan.y_m]))
    assert 'island area' in fig._suptitle.get_text()
    assert axis.get_xlim()[1] >= 150 and axis.get_ylim()[1] >= 90


def test_a_plan_without_an_area_is_drawn_on_the_papers_rectangle_and_no_plan_no_figure():
    fig = track_path(_analysis(circle_plan(n=100)))
    edge = np.column_stack(
        [ln for ln in fig.axes[0].get_lines() if ln.get_label() == 'area edge'][0].get_data())
    assert np.allclose(edge[:-1], [(0, 0), (175, 0), (175, 70), (0, 70)])
    assert not [p for p in fig.axes[0].patches if p.get_label() == 'no-go zone']
    assert track_path(_analysis(None)) is None
