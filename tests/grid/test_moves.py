import numpy as np

from gbnn_mission.grid.gridmap import GridMap
from gbnn_mission.grid.moves import (
    NEIGHBOURS,
    allowed_neighbours,
    geodesic_path,
    move_allowed,
    reachable_mask,
    shortest_path_dag,
)


def test_neighbour_numbering_follows_fig3():
    # paper: 1 bottom-left, then clockwise: left, top-left, top, top-right, right, bottom-right, bottom
    assert NEIGHBOURS == ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))


def test_no_corner_cutting():
    g = GridMap.from_text("#.\n..")  # obstacle at (0, 1)
    assert not move_allowed(g.free, (0, 0), (1, 1))  # side (0, 1) is blocked
    assert move_allowed(g.free, (0, 0), (1, 0))
    assert [c for _, c in allowed_neighbours(g.free, (1, 0))] == [(0, 0), (1, 1)]


def test_diagonal_gap_is_not_a_passage():
    g = GridMap.from_text(".#\n#.")
    reach = reachable_mask(g.free, (0, 1))
    assert reach.sum() == 1  # (1, 0) only touches diagonally past two obstacles


def test_reachable_matches_bfs_on_random_maps():
    rng = np.random.default_rng(3)
    for _ in range(20):
        free = rng.random((12, 15)) > 0.3
        free[0, 0] = True
        fast = reachable_mask(free, (0, 0))
        # reference: plain BFS with move_allowed
        seen = {(0, 0)}
        todo = [(0, 0)]
        while todo:
            c = todo.pop()
            for _, n in allowed_neighbours(free, c):
                if n not in seen:
                    seen.add(n)
                    todo.append(n)
        ref = np.zeros_like(free)
        for x, y in seen:
            ref[y, x] = True
        assert np.array_equal(fast, ref)


def test_geodesic_and_dag_agree_on_length():
    g = GridMap.from_text("S...\n.##.\n.#..\n....")
    targets = np.zeros_like(g.free)
    targets[1, 2] = True  # cell (2, 1)
    p = geodesic_path(g.free, (0, 3), targets)
    dag = shortest_path_dag(g.free, (0, 3), targets)
    assert p[-1] == (2, 1) and dag[(2, 1)] == len(p)
    for i, c in enumerate(p, start=1):
        assert dag[c] == i  # every cell of a shortest path is in the DAG at its depth
    assert geodesic_path(g.free, (0, 3), np.zeros_like(g.free)) is None


def test_small_maps_flood_to_the_same_component_as_scipy_labels():
    # maps up to SMALL_FILL cells are flooded in Python (no scipy import, docs/cli.md, Start-up)
    from scipy import ndimage

    from gbnn_mission.grid.moves import SMALL_FILL, _flood4
    rng = np.random.default_rng(3)
    for _ in range(200):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        passable = rng.random((h, w)) < rng.random()
        ys, xs = np.nonzero(passable)
        if not len(xs):
            continue
        i = int(rng.integers(len(xs)))
        start = (int(xs[i]), int(ys[i]))
        labels, _ = ndimage.label(passable)
        expect = labels == labels[start[1], start[0]]
        assert np.array_equal(_flood4(passable, start), expect)
        assert np.array_equal(reachable_mask(passable, start), expect)
    assert 40 * 40 <= SMALL_FILL


def test_the_c_flood_and_the_fallbacks_find_the_same_component(monkeypatch):
    # with the C library (any size), without it: Python up to SMALL_FILL cells, scipy above
    from scipy import ndimage

    import gbnn_mission.grid.moves as moves
    from tests.native.conftest import require_native
    require_native()
    rng = np.random.default_rng(5)
    cases = [(int(h), int(w)) for h, w in rng.integers(1, 60, (60, 2))] + [(180, 150)]
    for h, w in cases:
        passable = rng.random((h, w)) < rng.random()
        ys, xs = np.nonzero(passable)
        if not len(xs):
            continue
        i = int(rng.integers(len(xs)))
        start = (int(xs[i]), int(ys[i]))
        labels, _ = ndimage.label(passable)
        expect = labels == labels[start[1], start[0]]
        assert np.array_equal(moves.reachable_mask(passable, start), expect)  # C
        with monkeypatch.context() as m:
            m.setattr(moves, "_native", lambda: None)
            assert np.array_equal(moves.reachable_mask(passable, start), expect)  # Python or scipy
    assert 180 * 150 > moves.SMALL_FILL  # the last case takes scipy without the library
    assert not moves.reachable_mask(np.ones((3, 3), bool), (5, 0)).any()  # off the map
