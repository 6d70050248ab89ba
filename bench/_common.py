"""Shared bench code: the generated 2 km survey, the peer planner, path and coverage figures.

Used by bench/scale.py and bench/survey_paths.py (and bench/grid_paths.py for the map lists).
Nothing here is part of the package; it only reads ``gbnn_mission``'s public values.

The peer is `coverage-path-planner` (``pip install .[bench]``; C++ boustrophedon, pattern
"lines"). It gets the water of a :class:`~gbnn_mission.geo.gridding.SurveyGrid`: the survey
minus the union of the grid's keepouts (obstacles and islands grown by their clearance, in
projected metres), so both planners avoid exactly the same areas; lane spacing = the cell size,
lanes half a spacing from every border, no border laps.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared" / "scenarios"
EXAMPLES = REPO / "gbnn_mission" / "examples"
PY = sys.executable
#: Lanes further than this many coordinate units from the origin make the peer return an empty or
#: clipped path (measured: a 1200 m square in metres gives an empty path), so it is fed local
#: coordinates in units of at least extent / PEER_MAX_UNITS metres (its result is nearly
#: scale-free, see PEER_UNIT_FACTORS).
PEER_MAX_UNITS = 250.0
#: A heading change of more than this (degrees) between consecutive legs is a turn.
TURN_DEG = 1.0


# -- another revision's tree (bench/swath.py, bench/against.py, bench/planner_time.py) ----------

def build_kernels(tree: Path) -> None:
    """Build the C kernels of the checkout at ``tree`` (a git worktree of another revision) from its
    own sources, beside them: a library built from other sources is refused by its loader
    (gbnn_mission/native/digest.py), which would plan that side on numba instead. Raises
    RuntimeError when the build fails or leaves no library."""
    import subprocess
    out = subprocess.run([PY, "setup.py", "-q", "build_ext", "--inplace"], cwd=tree, capture_output=True, text=True)
    if out.returncode or not list((Path(tree) / "gbnn_mission" / "native").glob("_gbnn*.so")):
        raise RuntimeError(f"building the C kernels of {tree} failed:\n{out.stderr[-2000:]}")


# -- the generated survey (bench/scale.py, bench/survey_paths.py) ------------------------------

def survey_files(tmp: Path, side_m: float, obstacles: int, seed: int = 2):
    """A side_m square survey near Hobart with ``obstacles`` rectangles (10..80 m), as GeoJSON."""
    rng = np.random.default_rng(seed)
    lat0, lon0 = -42.95, 147.40
    dlat = 1 / 111_320.0
    dlon = 1 / (111_320.0 * math.cos(math.radians(lat0)))

    def ring(x0, y0, x1, y1):
        pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
        return [[lon0 + x * dlon, lat0 + y * dlat] for x, y in pts]

    def fc(polys, role=None):
        feats = [{"type": "Feature", "properties": {"name": f"o{i}", **({"role": role} if role else {})},
                  "geometry": {"type": "Polygon", "coordinates": [p]}} for i, p in enumerate(polys)]
        return {"type": "FeatureCollection", "features": feats}

    rects = []
    for _ in range(obstacles):
        x, y = rng.uniform(50, side_m - 150, 2)
        a, b = rng.uniform(10, 80, 2)
        rects.append((x, y, x + a, y + b))
    s, o = tmp / "square.survey.geojson", tmp / "square.obstacles.geojson"
    s.write_text(json.dumps(fc([ring(0, 0, side_m, side_m)], role="survey")))
    o.write_text(json.dumps(fc([ring(*r) for r in rects])))
    return s, o


# -- polylines ---------------------------------------------------------------------------------

def polyline_stats(pts, turn_deg: float = TURN_DEG) -> dict:
    """Length (m), points, legs, turns (heading change > ``turn_deg`` between consecutive legs)
    and the sum of the turn angles (degrees) of an (N, 2) polyline in metres. Repeated points
    (zero-length legs, e.g. where mission parts join) are dropped first."""
    p = np.asarray(pts, float).reshape(-1, 2)
    if len(p) > 1:
        keep = np.r_[True, np.hypot(*np.diff(p, axis=0).T) > 1e-6]
        p = p[keep]
    d = np.diff(p, axis=0)
    length = float(np.hypot(*d.T).sum()) if len(d) else 0.0
    if len(d) < 2:
        return {"length_m": length, "points": int(len(p)), "legs": int(len(d)), "turns": 0,
                "turn_sum_deg": 0.0}
    h = np.arctan2(d[:, 1], d[:, 0])
    dh = np.degrees(np.abs(np.angle(np.exp(1j * (h[1:] - h[:-1])))))
    turns = dh > turn_deg
    return {"length_m": length, "points": int(len(p)), "legs": int(len(d)),
            "turns": int(np.count_nonzero(turns)), "turn_sum_deg": float(dh[turns].sum())}


def mission_track_m(plan) -> np.ndarray:
    """The exported track of a ``SurveyPlan`` in the grid's projected metres: the launch point, then
    every part's NAV_WAYPOINT items after its home (item 0), the parts joined (a part starts at the
    waypoint where the previous one ended; the repeat is dropped by :func:`polyline_stats`)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    lat, lon = plan.launch_latlon
    lons, lats = [lon], [lat]
    for m in plan.missions:
        for it in m.items[1:]:
            if it.command == mavlink.MAV_CMD_NAV_WAYPOINT:
                lons.append(it.lon)
                lats.append(it.lat)
    e, n = plan.grid.lonlat_to_metres(np.array(lons), np.array(lats))
    return np.column_stack([e, n])


def swept_cells(path_m, grid, *, tolerance: float = 0.01) -> np.ndarray:
    """Mask [y, x] of ``grid``'s cells whose centre is within half a cell size (+ ``tolerance`` of
    a cell) of the polyline ``path_m`` (projected metres): the cells a swath of one lane spacing,
    centred on the path, sweeps.

    Exact per segment: the path is sampled every half cell in the grid frame (cell units, centres at
    integers); a centre within 0.5 + tolerance of a segment is within 0.56 of that segment's nearest
    sample, hence one of the sample's four surrounding integer points, whose exact distance to the
    segment is then checked."""
    p = np.asarray(path_m, float).reshape(-1, 2)
    nav = grid.navigable
    h, w = nav.shape
    u, v = grid.frame.to_grid(p[:, 0], p[:, 1])
    q = np.column_stack([np.asarray(u) / grid.cell_size - 0.5, np.asarray(v) / grid.cell_size - 0.5])
    hit = np.zeros_like(nav)
    r2 = (0.5 + tolerance) ** 2
    if len(q) == 1:
        q = np.vstack([q, q])
    a, b = q[:-1], q[1:]
    seg = b - a
    seglen = np.hypot(*seg.T)
    nsamp = np.maximum(1, np.ceil(seglen / 0.5).astype(np.int64)) + 1
    starts = np.r_[0, np.cumsum(nsamp)[:-1]]
    chunk = 2_000_000
    total = int(nsamp.sum())
    for c0 in range(0, total, chunk):
        idx = np.arange(c0, min(total, c0 + chunk))
        si = np.searchsorted(starts, idx, side="right") - 1
        t = (idx - starts[si]) / np.maximum(nsamp[si] - 1, 1)
        pts = a[si] + seg[si] * t[:, None]
        fl = np.floor(pts).astype(np.int64)
        for dx in (0, 1):
            for dy in (0, 1):
                cx, cy = fl[:, 0] + dx, fl[:, 1] + dy
                ok = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
                cx, cy, s = cx[ok], cy[ok], si[ok]
                aa, dd, ll = a[s], seg[s], seglen[s]
                rel = np.column_stack([cx, cy]) - aa
                tt = np.where(ll > 0, np.clip((rel * dd).sum(axis=1) / np.maximum(ll * ll, 1e-300), 0, 1), 0)
                off = rel - dd * tt[:, None]
                near = (off * off).sum(axis=1) <= r2
                hit[cy[near], cx[near]] = True
    return hit


def inner_cells(grid) -> np.ndarray:
    """Mask [y, x] of the navigable cells whose centre is at least half a cell size inside the water
    (the survey minus the grown keepouts): the cells a boustrophedon whose lanes keep half a spacing
    from every border can reach. The others lie along the survey's outer edge, where a navigable
    cell only needs its centre inside."""
    import shapely
    water = grid.area_m
    if grid.keepouts:
        water = water.difference(shapely.union_all([k.geometry for k in grid.keepouts]))
    inner = grid.frame.geometry_to_grid(water).buffer(-grid.cell_size / 2 + 1e-3)
    shapely.prepare(inner)
    ys, xs = np.nonzero(grid.navigable)
    out = np.zeros_like(grid.navigable)
    for c in range(0, len(xs), 1_000_000):
        x, y = xs[c:c + 1_000_000], ys[c:c + 1_000_000]
        out[y, x] = shapely.contains_xy(inner, (x + 0.5) * grid.cell_size, (y + 0.5) * grid.cell_size)
    return out


def coverage_figures(path_m, grid, inner=None, *, sample: int = 20_000) -> dict:
    """Fractions of the navigable cells, and of the :func:`inner_cells`, that ``path_m`` sweeps;
    and how far the farthest unswept navigable centre is from the path (metres; over a seeded
    sample of ``sample`` unswept cells when there are more)."""
    import shapely
    hit = swept_cells(path_m, grid)
    nav = grid.navigable
    inner = inner_cells(grid) if inner is None else inner
    n, ni = int(np.count_nonzero(nav)), int(np.count_nonzero(inner))
    ys, xs = np.nonzero(nav & ~hit)
    gap = 0.0
    if len(xs):
        if len(xs) > sample:
            pick = np.random.default_rng(0).choice(len(xs), sample, replace=False)
            xs, ys = xs[pick], ys[pick]
        c = grid.cell_to_metres(np.column_stack([xs, ys]))
        p = np.asarray(path_m, float).reshape(-1, 2)
        line = shapely.LineString(p) if len(p) > 1 else shapely.Point(p[0])
        gap = float(shapely.distance(shapely.points(c), line).max())
    return {"swept_navigable": float(np.count_nonzero(hit & nav) / n) if n else 1.0,
            "swept_inner": float(np.count_nonzero(hit & inner) / ni) if ni else 1.0,
            "inner_cells": ni, "unswept_cells": int(n - np.count_nonzero(hit & nav)), "max_gap_m": gap}


def leg_checks(path_m, grid) -> dict:
    """Legs of the polyline ``path_m`` (projected metres) that leave the survey area, and that touch
    a grown keepout (obstacle or island grown by its clearance); and the metres of path outside
    the survey and inside the keepouts."""
    import shapely
    p = np.asarray(path_m, float).reshape(-1, 2)
    if len(p) > 1:
        p = p[np.r_[True, np.hypot(*np.diff(p, axis=0).T) > 1e-6]]
    if len(p) < 2:
        return {"legs": 0, "legs_outside": 0, "legs_in_keepout": 0, "outside_m": 0.0, "in_keepout_m": 0.0}
    legs = shapely.linestrings(np.stack([p[:-1], p[1:]], axis=1))
    area = grid.area_m
    shapely.prepare(area)
    out = ~shapely.covers(area, legs)
    out_m = float(shapely.length(shapely.difference(legs[out], area)).sum()) if out.any() else 0.0
    bad, bad_m = np.zeros(len(legs), bool), 0.0
    if grid.keepouts:
        keep = grid.keepout_union_m()
        shapely.prepare(keep)
        bad = shapely.intersects(keep, legs)
        bad_m = float(shapely.length(shapely.intersection(legs[bad], keep)).sum()) if bad.any() else 0.0
    return {"legs": int(len(legs)), "legs_outside": int(np.count_nonzero(out)),
            "legs_in_keepout": int(np.count_nonzero(bad)), "outside_m": out_m, "in_keepout_m": bad_m}


# -- the peer ----------------------------------------------------------------------------------

def peer_available() -> bool:
    try:
        import coverage_path_planner  # noqa: F401
    except ImportError:
        return False
    return True


def peer_water(grid, launch_en):
    """The survey minus the grown keepouts, as (polygon, parts): the water polygon the peer plans
    (the part holding the launch point, else the largest) and how many parts there are."""
    import shapely
    from shapely.geometry import Point
    water = grid.area_m
    if grid.keepouts:
        water = water.difference(shapely.union_all([k.geometry for k in grid.keepouts]))
    parts = sorted(shapely.get_parts(water), key=lambda g: -g.area)
    here = Point(*launch_en)
    chosen = next((g for g in parts if g.covers(here)), parts[0])
    return chosen, len(parts)


def lane_angles_deg(grid) -> list[float]:
    """The peer's candidate lane directions (degrees counter-clockwise from east, its ``angle``
    convention): east, north, and along and across our lane frame."""
    ours = (90.0 - grid.lane_angle_deg) % 180.0
    out = []
    for a in (0.0, 90.0, ours, (ours + 90.0) % 180.0):
        if all(abs(((a - b + 90) % 180) - 90) > 1e-6 for b in out):
            out.append(a)
    return out


#: The peer's path changes by up to ~1% with the coordinate unit (floating-point lane phase: on
#: lake-bay at 4 m, 58.5..59.4 km for units of 0.7..43 m, coverage unchanged), so it is run at
#: these multiples of the base unit and keeps its best: a bar on the strict side for us.
PEER_UNIT_FACTORS = (1.0, 1.25, 1.6)


def peer_plan(grid, launch_en, *, spacing: float | None = None, angles_deg=None,
              unit_factors=PEER_UNIT_FACTORS, laps: bool = False) -> dict:
    """The peer's boustrophedon on ``grid``'s water from ``launch_en`` (projected metres): the best
    (shortest) of its lane directions and coordinate units. ``laps``: with one lap around the
    border and around each obstacle (its mowBorder and mowExclusionsBorder). Returns its path
    (metres), polyline figures and timings; ``{"error": ...}`` if no run gave a path."""
    import coverage_path_planner as cpp
    spacing = float(spacing or grid.cell_size)
    water, nparts = peer_water(grid, launch_en)
    minx, miny, maxx, maxy = water.bounds
    base = max(spacing, max(maxx - minx, maxy - miny) / PEER_MAX_UNITS)
    tried, best = [], None
    for unit in (base * f for f in unit_factors):
        def poly(ring, unit=unit):
            xy = np.asarray(ring.coords)[:-1]
            return cpp.Polygon([cpp.Point((x - minx) / unit, (y - miny) / unit) for x, y in xy])

        env = cpp.Environment(poly(water.exterior))
        for hole in water.interiors:
            env.addObstacle(poly(hole))
        start = cpp.Point((launch_en[0] - minx) / unit, (launch_en[1] - miny) / unit)
        for a in (angles_deg if angles_deg is not None else lane_angles_deg(grid)):
            st = cpp.PathSettings()
            st.pattern, st.offset, st.angle = "lines", spacing / unit, math.radians(a)
            st.distanceToBorder, st.mowArea = spacing / 2 / unit, True
            st.mowBorder, st.mowExclusionsBorder = laps, laps
            t0 = time.perf_counter()
            r = cpp.PathService().computeFullTask(env, st, start)
            dt = time.perf_counter() - t0
            pts = np.array([(q.x, q.y) for q in r.path.getPoints()], float).reshape(-1, 2)
            path = pts * unit + [minx, miny]
            stats = polyline_stats(path)
            tried.append({"angle_deg": a, "unit_m": unit, "seconds": dt, "length_m": stats["length_m"],
                          "points": stats["points"]})
            if stats["points"] >= 2 and (best is None or stats["length_m"] < best["length_m"]):
                best = {**stats, "angle_deg": a, "unit_m": unit, "seconds": dt, "path_m": path}
    if best is None:
        return {"error": "empty path in every lane direction", "tried": tried, "water_parts": nparts}
    best["seconds_all_angles"] = float(sum(t["seconds"] for t in tried))
    best["tried"] = tried
    best["water_parts"] = nparts
    best["water_area_m2"] = float(water.area)
    return best
