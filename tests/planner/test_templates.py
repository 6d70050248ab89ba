"""The five templates of Fig. 3, on the worked examples of Sec. 3.1 (paper coordinates, from 1).

The paper's map is not given, so each neighbourhood is built locally on a 30x30 map: the lane the
vehicle just sailed is covered, the obstacle of the template is placed, the rest is uncovered.
"""

import numpy as np
import pytest

from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.planner.gbnn import GBNNPlanner


def paper(x, y):
    return (x - 1, y - 1)


def run_from(pp, pc, obstacles, *, moves, templates=True, covered=()):
    """Put the vehicle at pc (coming from pp), make ``moves`` moves, return the cells (paper)."""
    free = np.ones((30, 30), dtype=bool)
    for c in obstacles:
        x, y = paper(*c)
        free[y, x] = False
    cov = np.zeros_like(free)
    for c in (pp, *covered):
        x, y = paper(*c)
        cov[y, x] = True
    a, b = paper(*pp), paper(*pc)
    heading = (b[0] - a[0], b[1] - a[1])
    pl = GBNNPlanner(GridMap(free), start=b, heading=heading, advance=1, covered=cov,
                     use_templates=templates)
    out = []
    for _ in range(moves):
        m = pl.step()
        out.append(((m.cell[0] + 1, m.cell[1] + 1), m.kind))
    return out


def test_a_obstacle_above_turn_right_then_down():
    # (4,23) -> (4,24), obstacle above; then right to (5,24) and down to (5,23)
    got = run_from((4, 23), (4, 24), [(4, 25)], moves=2)
    assert got == [((5, 24), "template"), ((5, 23), "template")]
    # without the template Eq. 5 keeps going straight along the top
    assert [c for c, _ in run_from((4, 23), (4, 24), [(4, 25)], moves=2, templates=False)] == [(5, 24), (6, 24)]


def test_b_obstacle_below_turn_right_then_up():
    # read as (1,22) -> (1,21) with the obstacle row along y = 20 (Table 1); then (2,21), (2,22)
    wall = [(x, 20) for x in range(1, 13)]
    got = run_from((1, 22), (1, 21), wall, moves=2)
    assert got == [((2, 21), "template"), ((2, 22), "template")]
    assert [c for c, _ in run_from((1, 22), (1, 21), wall, moves=2, templates=False)] == [(2, 21), (3, 21)]


def test_c_obstacle_bottom_left_cover_left_first():
    # (30,27) -> (30,28), obstacle bottom-left; then left to (29,28)
    got = run_from((30, 27), (30, 28), [(29, 27)], moves=1)
    assert got == [((29, 28), "template")]
    assert run_from((30, 27), (30, 28), [(29, 27)], moves=1, templates=False)[0][0] == (30, 29)


def test_d_obstacle_top_left_cover_left_first():
    # (15,17) -> (15,16), obstacle top-left; then left to (14,16)
    got = run_from((15, 17), (15, 16), [(14, 17)], moves=1)
    assert got == [((14, 16), "template")]
    assert run_from((15, 17), (15, 16), [(14, 17)], moves=1, templates=False)[0][0] == (15, 15)


def test_e_obstacle_bottom_right_cover_below_first():
    # (28,28) -> (27,28), obstacle bottom-right; then down to (27,27)
    got = run_from((28, 28), (27, 28), [(28, 27)], moves=1)
    assert got == [((27, 27), "template")]
    assert run_from((28, 28), (27, 28), [(28, 27)], moves=1, templates=False)[0][0] == (26, 28)


def test_follow_up_is_dropped_when_already_covered():
    # template a, but (5,23) is covered already: the second move is Eq. 5's, not the template's
    got = run_from((4, 23), (4, 24), [(4, 25)], moves=2, covered=[(5, 23)])
    assert got[0] == ((5, 24), "template")
    assert got[1] == ((6, 24), "rule")


def test_map_edge_counts_as_obstacle_and_mirrors_for_leftward_sweeps():
    # heading up into the top edge, advancing right-to-left: template a mirrored turns left
    free = np.ones((5, 5), dtype=bool)
    cov = np.zeros_like(free)
    cov[:, 4] = True
    pl = GBNNPlanner(GridMap(free), start=(4, 4), heading=(0, 1), advance=-1, covered=cov)
    assert [pl.step().cell for _ in range(2)] == [(3, 4), (3, 3)]


@pytest.mark.parametrize("templates", [True, False])
def test_templates_keep_lanes_on_an_empty_map(templates):
    free = np.ones((10, 10), dtype=bool)
    r = GBNNPlanner(GridMap(free), start=(0, 9), use_templates=templates).run()
    m = r.metrics()
    assert m["coverage_rate"] == 1.0
    if templates:
        assert m["overlap_steps"] == 0 and m["total_steps"] == 99
        # boustrophedon: vertical lanes, 2 turns per lane change
        assert m["turns"] == 2 * 9


def test_lanes_extension_template_sails_a_short_extension_first_and_back():
    """The survey-grade sweep's extension template (planner/base.py EXTENSION_CELLS): lane x=1
    reaches 2 cells beyond the end of lane x=0; it is sailed up and back at once, no pocket."""
    from gbnn_mission.grid.gridmap import GridMap
    from gbnn_mission.planner import plan
    free = np.ones((6, 3), bool)
    free[4:, 0] = False
    g = GridMap(free, start=(0, 0))
    for mode in ("faithful", "fast"):
        r = plan(g, sweep="lanes", mode=mode)
        head = [tuple(c) for c in r.path[:11].tolist()]
        assert head == [(0, 0), (0, 1), (0, 2), (0, 3), (1, 3), (1, 4), (1, 5), (1, 4), (1, 3),
                        (1, 2), (1, 1)], mode
        assert r.overlap_steps == 2 and len(r.deadlocks) == 0 and r.metrics()["coverage_rate"] == 1.0


def test_lanes_extension_longer_than_the_limit_is_left_to_the_sweep():
    from gbnn_mission.grid.gridmap import GridMap
    from gbnn_mission.planner import plan
    from gbnn_mission.planner.base import EXTENSION_CELLS
    h = 4 + EXTENSION_CELLS + 1
    free = np.ones((h, 3), bool)
    free[4:, 0] = False
    r = plan(GridMap(free, start=(0, 0)), sweep="lanes")
    assert [tuple(c) for c in r.path[3:6].tolist()] == [(0, 3), (1, 3), (1, 2)]  # turns down at once
