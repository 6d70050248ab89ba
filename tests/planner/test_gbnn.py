import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gbnn_mission.errors import PlanningError
from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.planner.gbnn import GBNNPlanner, plan_grid
from gbnn_mission.planner.params import GBNNParams
from tests.checkers import (
    block_ahead_and_finish,
    check_complete,
    check_metrics,
    check_moves,
    check_plan,
)
from tests.conftest import bundled_grid_maps, shared_grid_maps

#: The paper's GBNN overlap on its own 30x30 map (Table 4): 64 / 565.
PAPER_OVERLAP = 0.1133


@pytest.mark.parametrize("path", shared_grid_maps() + bundled_grid_maps(), ids=lambda p: p.name)
def test_scenarios_fully_covered_with_all_invariants(path, faithful_plans):
    r = faithful_plans.get(path)  # plan_grid's plan, made once per run (test_fast checks it too)
    check_plan(r)


def test_empty_map_has_no_overlap(shared_scenarios, faithful_plans):
    m = faithful_plans.get(shared_scenarios / "grid" / "empty-30.map").metrics()
    assert m["overlap_steps"] == 0 and m["total_steps"] == 899 and m["deadlocks"] == 0


@pytest.mark.parametrize("name", ["paper-like-30.map", "u-trap-40x30.map"])
def test_overlap_at_most_the_papers(shared_scenarios, name, faithful_plans):
    m = faithful_plans.get(shared_scenarios / "grid" / name).metrics()
    assert m["coverage_rate"] == 1.0
    assert m["overlap_rate"] <= PAPER_OVERLAP, m


def test_deadlock_escape_leaves_at_once_and_never_repeats_a_cell(faithful_plans):
    r = faithful_plans.get(bundled_grid_maps()[0].parent / "paper-like-30.map")
    assert r.deadlocks, "the paper-like map must produce deadlocks"
    p = [tuple(c) for c in r.path.tolist()]
    assert all(a != b for a, b in zip(p, p[1:])), "the vehicle never stays in place"
    first = 0
    for d in r.deadlocks:
        i = p.index(d.cell, first)
        leg = p[i:i + d.steps + 1]
        assert len(set(leg)) == len(leg), f"escape from {d.cell} repeats a cell"
        # the escape sails over covered cells until an uncovered one is next door
        assert d.overlap_steps == d.steps >= 1
        assert all(r.overlaps[i:i + d.steps])
        first = i + 1
    m = r.metrics()
    assert m["escapes"]["landscape"] + m["escapes"]["geodesic"] == m["deadlocks"] == len(r.deadlocks)


def test_escape_is_a_shortest_path():
    # a corridor dead end: after the pocket the nearest uncovered cell is 4 moves away
    g = GridMap.from_text(
        "S....\n"
        "####.\n"
        ".....\n"
    )
    r = plan_grid(g)
    check_plan(r)


def test_flat_landscape_escape_is_geodesic():
    # a long covered corridor: from its far end the frontier is > 380 cells away, the landscape
    # underflows to 0 and the escape must still find the way (counted as geodesic)
    n = 420
    free = np.ones((3, n), dtype=bool)
    free[1, 1:n - 1] = False
    cov = np.zeros_like(free)
    cov[2, :] = True            # top row covered
    cov[0, :] = True
    cov[1, :] = True
    cov[0, 0] = False           # the one uncovered cell, at the far left bottom
    pl = GBNNPlanner(GridMap(free), start=(n - 1, 2), covered=cov)
    for _ in range(600):  # let the landscape settle: far from (0, 0) it is exactly 0
        pl.net.update(pl._I)
    assert pl.activity_at((n - 1, 2)) == 0.0
    r = pl.run()
    check_moves(r.path, free)
    assert r.deadlocks[0].kind == "geodesic"
    assert r.covered[0, 0] and r.total_steps == n + 1  # 419 along a row, 2 down or across
    assert r.metrics()["escapes"] == {"landscape": 0, "geodesic": 1}


def test_unreachable_cells_are_reported_not_looped_over():
    g = GridMap.from_text(
        "S.#..\n"
        "..#..\n"
        "###..\n"
    )
    r = plan_grid(g)
    m = r.metrics()
    assert m["reachable_cells"] == 4 and m["unreachable_cells"] == 6
    assert m["coverage_rate"] == 1.0 and m["total_steps"] == 3
    assert [2, 0] not in m["unreachable"] and [3, 2] in m["unreachable"]


def test_start_must_be_free_and_exist():
    with pytest.raises(PlanningError, match="no start"):
        GBNNPlanner(GridMap.from_text("...\n..."))
    with pytest.raises(Exception, match="obstacle"):
        GBNNPlanner(GridMap.from_text("..#\n..."), start=(2, 1))


def test_runs_are_deterministic():
    g = GridMap.from_file(bundled_grid_maps()[0].parent / "paper-like-30.map")
    assert np.array_equal(plan_grid(g).path, plan_grid(g).path)


def test_other_parameters_still_cover():
    g = GridMap.from_file(bundled_grid_maps()[0].parent / "pocket-12.map")
    for p in [GBNNParams(beta=0.3, c=0.2), GBNNParams(alpha=1.0, c=1.5), GBNNParams(radius=2, c=0.1)]:
        check_plan(plan_grid(g, params=p))


def test_snapshot_of_activity():
    g = GridMap.from_file(bundled_grid_maps()[0].parent / "pocket-12.map")
    r = plan_grid(g, snapshot_step=10)
    assert r.activity_step == 10 and r.activity.shape == (g.height, g.width)
    assert r.activity.max() == 1.0 and r.activity.min() == -1.0


# -- dynamic environment (Sec. 3.2, Fig. 7) --------------------------------------------------

def test_obstacle_appears_in_front_of_the_vehicle():
    free = np.ones((16, 16), dtype=bool)
    pl = GBNNPlanner(GridMap(free), start=(0, 15))
    r, new_free, before = block_ahead_and_finish(pl, moves=5, width=4, depth=3)
    assert (r.path[before] - r.path[before - 1]).tolist() == [0, -1]  # heading down the first lane
    check_moves(r.path[before:], new_free)  # after the change: never into the new obstacle
    check_complete(r.path, new_free)
    assert r.metrics()["coverage_rate"] == 1.0
    assert r.metrics()["reachable_cells"] == new_free.sum()


def test_obstacle_moves_away_after_coverage_ends():
    text = "S.......\n........\n..###...\n..###...\n........\n"
    g = GridMap.from_text(text)
    pl = GBNNPlanner(g)
    r1 = pl.run()
    assert pl.done and pl.step() is None
    freed = [(x, y) for y in range(g.height) for x in range(g.width) if not g.free[y, x]]
    assert pl.remove_obstacles(freed) == 6
    assert not pl.done
    r2 = pl.run()
    assert r2.covered.all() and r2.metrics()["coverage_rate"] == 1.0
    assert r2.total_steps > r1.total_steps
    check_moves(r2.path, np.ones_like(g.free))


def test_vehicle_cell_cannot_become_obstacle():
    pl = GBNNPlanner(GridMap.from_text("S..\n..."))
    with pytest.raises(PlanningError, match="vehicle's own cell"):
        pl.add_obstacles([pl.position])


def test_walled_off_by_a_new_obstacle_is_reported():
    pl = GBNNPlanner(GridMap.from_text("S.....\n......\n......"))
    pl.add_obstacles([(3, 0), (3, 1), (3, 2)])
    r = pl.run()
    assert r.metrics()["unreachable_cells"] == 6 and r.metrics()["coverage_rate"] == 1.0


# -- properties over random maps ---------------------------------------------------------------

@st.composite
def random_maps(draw):
    w = draw(st.integers(2, 14))
    h = draw(st.integers(2, 14))
    density = draw(st.floats(0.0, 0.45))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    free = rng.random((h, w)) >= density
    free_cells = np.argwhere(free)
    if len(free_cells) == 0:
        free[0, 0] = True
        free_cells = np.argwhere(free)
    y, x = free_cells[draw(st.integers(0, len(free_cells) - 1))]
    return GridMap(free, start=(int(x), int(y)))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_maps(), st.booleans())
def test_invariants_on_random_maps(grid, templates):
    r = plan_grid(grid, use_templates=templates)
    check_moves(r.path, grid.free)
    check_complete(r.path, grid.free)
    check_metrics(r)
    p = [tuple(c) for c in r.path.tolist()]
    assert all(a != b for a, b in zip(p, p[1:]))
