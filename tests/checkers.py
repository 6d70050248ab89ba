"""Reusable invariant checkers, shared by many tests.

Each raises AssertionError with a message naming the offending step or cell.
"""

from __future__ import annotations

import numpy as np

from gbnn_mission.grid.moves import reachable_mask


def _moves_look_valid(p: np.ndarray, free: np.ndarray, allow_stay: bool) -> bool:
    """True when no move of ``p`` can fail :func:`check_moves`'s step-by-step loop, decided on
    whole arrays (a plan's path has up to ~10^5 moves: the loop takes a second there). False
    when one might, or when a cell lies off the map at all (the loop then decides)."""
    if p.ndim != 2 or p.shape[1] != 2 or not np.issubdtype(p.dtype, np.integer):
        return False
    h, w = free.shape
    q = p.astype(np.int64)
    x, y = q[:, 0], q[:, 1]
    if len(q) and not ((x >= 0) & (x < w) & (y >= 0) & (y < h)).all():
        return False
    dx, dy = x[1:] - x[:-1], y[1:] - y[:-1]
    stay = (dx == 0) & (dy == 0)
    if stay.any() and not allow_stay:
        return False
    move = ~stay
    if (np.maximum(np.abs(dx), np.abs(dy))[move] != 1).any():
        return False
    x0, y0, x1, y1 = x[:-1], y[:-1], x[1:], y[1:]
    if not free[y1[move], x1[move]].all():
        return False
    diag = move & (dx != 0) & (dy != 0)
    return bool((free[y0[diag], x1[diag]] & free[y1[diag], x0[diag]]).all())


def check_moves(path, free: np.ndarray, *, allow_stay: bool = False) -> None:
    """Every move goes to an 8-neighbour (or stays, if allowed), never into an obstacle, and
    never cuts a corner (a diagonal needs both side cells free). Checked on whole arrays first;
    only a path that may fail is walked step by step, for the message naming the move."""
    p = np.asarray(path)
    if _moves_look_valid(p, free, allow_stay):
        return
    h, w = free.shape
    for i in range(1, len(p)):
        (x0, y0), (x1, y1) = p[i - 1], p[i]
        dx, dy = int(x1 - x0), int(y1 - y0)
        if (dx, dy) == (0, 0):
            assert allow_stay, f"move {i}: stays in place at ({x1}, {y1})"
            continue
        assert max(abs(dx), abs(dy)) == 1, f"move {i}: ({x0},{y0})->({x1},{y1}) is not to a neighbour"
        assert 0 <= x1 < w and 0 <= y1 < h, f"move {i}: ({x1},{y1}) is off the map"
        assert free[y1, x1], f"move {i}: ({x1},{y1}) is an obstacle"
        if dx and dy:
            assert free[y0, x1] and free[y1, x0], (
                f"move {i}: ({x0},{y0})->({x1},{y1}) cuts the corner of an obstacle")


def check_complete(path, free: np.ndarray, start=None) -> None:
    """Every free cell reachable from the start is on the path."""
    p = np.asarray(path)
    start = tuple(p[0]) if start is None else start
    reach = reachable_mask(free, start)
    visited = np.zeros_like(free)
    visited[p[:, 1], p[:, 0]] = True
    missed = reach & ~visited
    ys, xs = np.nonzero(missed)
    assert not len(xs), f"{len(xs)} reachable cells not covered, e.g. ({xs[0]}, {ys[0]})"


def check_metrics(result) -> None:
    """The reported metrics agree with the path (static maps)."""
    m = result.metrics()
    p = np.asarray(result.path)
    assert m["total_steps"] == len(p) - 1
    # every step onto a cell already on the path overlaps: all steps but the first visits
    cells = np.unique(p, axis=0) if len(p) else p.reshape(0, 2)
    overlaps = len(p) - len(cells)
    assert m["overlap_steps"] == overlaps, (m["overlap_steps"], overlaps)
    h, w = result.reachable.shape
    inb = (cells[:, 0] >= 0) & (cells[:, 0] < w) & (cells[:, 1] >= 0) & (cells[:, 1] < h)
    assert m["covered_cells"] == int(np.count_nonzero(result.reachable[cells[inb, 1], cells[inb, 0]]))
    assert m["total_steps"] >= m["reachable_cells"] - 1
    d = np.diff(p, axis=0)
    d = d[np.any(d != 0, axis=1)]  # a stay (BNN's wait) has no heading
    turns = int(np.count_nonzero(np.any(d[1:] != d[:-1], axis=1))) if len(d) > 1 else 0
    assert m["turns"] == turns
    assert m["deadlocks"] == m["escapes"]["landscape"] + m["escapes"]["geodesic"]
    rate = m["overlap_steps"] / m["total_steps"] if m["total_steps"] else 0.0
    assert abs(m["overlap_rate"] - rate) < 1e-12


def check_plan(result, free=None) -> None:
    """All grid-plan invariants at once."""
    free = result.free if free is None else free
    check_moves(result.path, free)
    check_complete(result.path, free)
    check_metrics(result)
    assert result.metrics()["coverage_rate"] == 1.0


# -- missions and exported coordinates (survey -> mission) --------------------------------------

def check_mission_seq(mission) -> None:
    """Seq numbers run 0..N-1, item 0 is home, every item has a finite z."""
    import math
    assert len(mission.items) >= 1, "a mission has at least home"
    for i, it in enumerate(mission.items):
        assert it.seq == i, f"item {i} has seq {it.seq}"
        assert math.isfinite(it.z)


def check_legs_clear(missions, survey_lonlat, keepouts_lonlat, epsg: int, *, launch=None,
                     tol_m: float = 0.0, docks: bool = False) -> int:
    """Every leg between consecutive positioned items (launch first, across parts) stays inside
    the survey and clear of every grown obstacle, checked with shapely in metres on the exported
    1e-7 degree coordinates. ``docks``: the launch point may be outside the survey; the first
    leg may then leave it only on one piece that starts at the launch point (and, for a mission
    that returns home, the last leg on one piece that ends there). Returns the number of legs
    checked."""
    import shapely
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    from pyproj import Transformer
    from shapely.geometry import LineString

    t = Transformer.from_crs(4326, epsg, always_xy=True)

    def proj(g):
        return shapely.transform(g, lambda c: np.column_stack(t.transform(c[:, 0], c[:, 1])))

    area = proj(survey_lonlat).buffer(tol_m)
    keep = [proj(k).buffer(-tol_m) if tol_m else proj(k) for k in keepouts_lonlat]
    pts = [] if launch is None else [(launch[1], launch[0])]
    for m in missions:
        for it in m.items[1:]:
            if it.has_position and it.command != mavlink.MAV_CMD_NAV_LAND:  # surfaces in place
                p = (it.lon, it.lat)
                if not pts or pts[-1] != p:
                    pts.append(p)
    xy = np.column_stack(t.transform(*np.asarray(pts).T))
    n = 0
    for i, (a, b) in enumerate(zip(xy[:-1], xy[1:])):
        leg = LineString([a, b])
        dock = a if i == 0 else b if i == len(xy) - 2 else None
        if docks and dock is not None and not area.covers(leg):
            out = [g for g in shapely.get_parts(leg.difference(area)) if g.length > 1e-6]
            assert len(out) == 1 and out[0].distance(shapely.Point(dock)) < 1e-6, \
                f"leg {a} -> {b} leaves the survey other than at the dock"
        else:
            assert area.covers(leg), f"leg {a} -> {b} leaves the survey"
        for k in keep:
            assert not k.intersects(leg), f"leg {a} -> {b} touches a grown obstacle"
        n += 1
    return n


# -- missions on the vehicle (transport / mock tests) ----------------------------------------------

def check_readback(sent, got) -> None:
    """``got`` is what ArduSub returns for ``sent``: same count, item 0 not compared, and each item
    exactly (float32 for floats) what ArduSub stores for it. The stored form comes from the mock's
    own model of AP_Mission (``sitl.mission_store.stored_form``, checked against a recorded SITL
    read-back in tests/transport/test_verify.py), not from the transport's verifier."""
    import math

    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from sitl.mission_store import stored_form

    assert len(got) == len(sent), f"{len(got)} items read back, {len(sent)} sent"
    check_mission_seq(got)
    for s, g in zip(sent.items[1:], got.items[1:]):
        msg = mavlink.MAVLink_mission_item_int_message(1, 1, s.seq, s.frame, s.command, 0, s.autocontinue,
                                                       s.param1, s.param2, s.param3, s.param4, s.x, s.y, s.z, 0)
        want = stored_form(msg)
        assert not isinstance(want, int), f"item {s.seq}: ArduSub refuses it ({want}), yet it was read back"
        for f in ("command", "frame", "x", "y", "z", "param1", "param2", "param3", "param4", "autocontinue"):
            w, v = getattr(want, f), getattr(g, f)
            same = (math.isnan(w) and math.isnan(v)) if isinstance(w, float) and math.isnan(w) else _f32(w) == _f32(v)
            assert same, f"item {s.seq}: {f} sent {getattr(s, f)!r}, expected back {w!r}, read {v!r}"


def _f32(v):
    import struct
    return struct.unpack("<f", struct.pack("<f", v))[0] if isinstance(v, float) else v


def check_reached_in_order(reached, first: int, last: int) -> None:
    """MISSION_ITEM_REACHED went first..last, each once, in order."""
    assert list(reached) == list(range(first, last + 1)), f"REACHED sequence {list(reached)} != {first}..{last}"


def check_track_avoids(track, polygons_lonlat) -> None:
    """No point of a true track (objects with .lat/.lon) lies inside any lon/lat polygon."""
    from shapely.geometry import Point

    for i, p in enumerate(track):
        for k, poly in enumerate(polygons_lonlat):
            assert not poly.covers(Point(p.lon, p.lat)), f"track point {i} ({p.lat}, {p.lon}) is inside obstacle {k}"


def block_ahead_and_finish(planner, *, moves: int, width: int, depth: int):
    """Sail ``moves`` moves, put a ``width`` x ``depth`` block of obstacle cells just ahead of the
    vehicle (it heads down a lane), finish the plan, and return (result, new free map, index of
    the path where the change happened)."""
    for _ in range(moves):
        planner.step()
    x, y = planner.position
    block = [(x + dx, y - dy) for dx in range(0, width) for dy in range(1, depth + 1)]
    assert planner.add_obstacles(block) == len(block)
    before = len(planner.path) - 1
    result = planner.run()
    free = result.free.copy()
    for bx, by in block:
        assert not free[by, bx]
    return result, free, before


def check_track_covers(route_cells, covered: np.ndarray, *, tol: float = 0.5) -> None:
    """Every covered cell's centre lies within ``tol`` cells of the route's track (vertices
    ``route_cells`` (M, 2) x, y at cell centres): the vehicle really sails over what is counted."""
    import shapely
    c = np.asarray(route_cells, float).reshape(-1, 2) + 0.5
    ys, xs = np.nonzero(covered)
    pts = shapely.points(xs + 0.5, ys + 0.5)
    track = shapely.LineString(c) if len(c) > 1 else shapely.Point(c[0])
    d = shapely.distance(pts, track)
    far = np.flatnonzero(d > tol + 1e-9)
    assert not len(far), f"{len(far)} covered cells off the track, e.g. {(int(xs[far[0]]), int(ys[far[0]]))}"
