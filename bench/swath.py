"""Benchmark: the water the swath sweeps (issue 23), ours beside the peer with and without laps.

    python bench/swath.py [--quick] [--json] [--png DIR]

For every shipped and shared survey (lake-bay at 4 m and 10 m, the bundled harbour as GeoJSON at
10 m and 5 m, as KML and as a QGC geoFence at 10 m, and a 50 x 60 m survey with one obstacle at
5 m: the SITL's) it plans with ``gbnn_mission.pipeline.plan_survey`` under each design of the
edge stage (path/swath.py ``EdgeOptions``):

- ``centres``: the route through the cell centres, as before issue 23 (``edges=None``);
- ``lane ends``: lane ends run on to the water's edge, no passes;
- ``lane ends half``: lane ends run to half a spacing short of the edge, with passes;
- ``lane ends to the edge``: every lane end run on to the edge, with passes;
- ``passes only``: passes where water is left, lane ends as planned;
- ``no transits``: lane ends and passes, a pass never in place of a transit leg;
- ``kept``: each lane end run on only as far as its swath needs to sweep what is left in its
  band, then passes, in place of transits where cheaper (the default);

and ``kept`` again with ``--edge-margin`` 1 m and 2 m (what the margin costs in swept water).

The swept share is measured on the exported waypoints (the launch point and every NAV_WAYPOINT,
projected to the grid's metres): the track grown by half the spacing, joined round, against the
survey minus every grown obstacle (path/swath.py ``swept_share``). Every exported leg is checked
to stay inside the survey (and the margin) and clear of every grown obstacle (exactly, in metres).

The peer: coverage-path-planner (bench/_common.py ``peer_plan``: lines, spacing = the cell size,
half a spacing from the border, the best of its lane directions and coordinate units), without
laps and with one lap around the border and each obstacle, on the same water from the same launch.

Targets (issue 23): swept share >= 0.995 (>= 0.99 on a survey under 100 m across) and >= the
peer-with-laps' share; length <= the peer-with-laps' and, on lake-bay at 4 m, <= 1.05x the peer
without laps; no leg outside or into a keepout. Then the planning time of the 2 km square at 2 m
(40 obstacles, bench/_common.py): ``plan_survey`` of the code before the edge stage (the parent
of the commit that added path/swath.py, or ``--base REV``, checked out in a worktree) and of this tree, in alternate child processes,
each warmed by one plan first, median of 3: the ratio (target <= 1.2); and where this tree's time
goes (the same plan once more in each of its child processes, its steps timed: not in the ratio).
``--quick`` skips it.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

SHARE = 0.995
SHARE_SMALL = 0.99
SMALL_M = 100.0
LAKE_PEER = 1.05
TIME_RATIO = 1.2
#: "At least the peer-with-laps' share" to 10 parts per million of the water (0.25 m2 of
#: lake-bay): below that, the two tracks' swaths differ by the polygons of their round ends and
#: joins (32-gons), not by water either one leaves
PEER_SHARE_SLACK = 1e-5


def designs():
    from gbnn_mission.path.swath import EdgeOptions
    return (("centres", None), ("lane ends", EdgeOptions(lane_ends="edge", passes=False)),
            ("lane ends half", EdgeOptions(lane_ends="half")),
            ("lane ends to the edge", EdgeOptions(lane_ends="edge")),
            ("passes only", EdgeOptions(lane_ends="none")),
            ("no transits", EdgeOptions(transits=False)), ("kept", EdgeOptions()))


def small_survey(tmp: Path) -> tuple[Path, Path]:
    """The SITL test's survey: 50 x 60 m near the SITL's home with a 6 x 8 m obstacle."""
    lat0, lon0 = 47.397742, 8.545594
    dlat, dlon = 1 / 111_320.0, 1 / (111_320.0 * math.cos(math.radians(lat0)))

    def ring(x0, y0, x1, y1):
        return [[lon0 + x * dlon, lat0 + y * dlat] for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0))]
    s, o = tmp / "small.survey.geojson", tmp / "small.obstacles.geojson"
    s.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [ring(10, 10, 60, 70)]}}]}))
    o.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "rock", "buffer_m": 2},
         "geometry": {"type": "Polygon", "coordinates": [ring(30, 35, 36, 43)]}}]}))
    return s, o


def cases(tmp: Path):
    ex, geo = C.EXAMPLES, C.SHARED / "geo"
    out = []
    if (geo / "lake-bay.survey.geojson").exists():
        for cell in (4.0, 10.0):
            out.append((f"lake-bay {cell:g} m", geo / "lake-bay.survey.geojson", [geo / "lake-bay.obstacles.geojson"], 2.0, cell))
    for cell in (10.0, 5.0):
        out.append((f"harbour {cell:g} m", ex / "harbour.survey.geojson", [ex / "harbour.obstacles.geojson"], 1.0, cell))
    out.append(("harbour.kml 10 m", ex / "harbour.kml", [], 1.0, 10.0))
    out.append(("harbour-fence.plan 10 m", ex / "harbour-fence.plan", [], 1.0, 10.0))
    s, o = small_survey(tmp)
    out.append(("small 50x60 m, 5 m", s, [o], 0.0, 5.0))
    return out


def judge(plan, margin: float = 0.0) -> dict:
    from gbnn_mission.path.swath import swept_share, water_m
    from gbnn_mission.pipeline import track_metres
    g = plan.grid
    track = track_metres(g, plan.missions, plan.launch_latlon)
    st = C.polyline_stats(track)
    chk = C.leg_checks(track, g)
    out = {"share": swept_share(track, water_m(g), g.cell_size), "length_m": st["length_m"],
           "waypoints": plan.report["waypoint_count"], "collinear": collinear(track), "legs_outside": chk["legs_outside"],
           "legs_in_keepout": chk["legs_in_keepout"], "report_share": plan.report["swept_share"]}
    if margin > 0:
        import shapely
        inner = g.area_m.buffer(-margin + 0.01)
        legs = shapely.linestrings(np.stack([track[:-1], track[1:]], axis=1))
        out["legs_in_margin"] = int(np.count_nonzero(~shapely.covers(inner, legs[1:])))  # the launch leg aside
    return out


def collinear(track, tol_m: float = 0.01) -> int:
    """The vertices of a track within ``tol_m`` of the straight leg between their neighbours,
    going on forward: a waypoint that could be dropped without moving the track by more."""
    t = np.asarray(track, float)
    if len(t) < 3:
        return 0
    ab, ac = t[1:-1] - t[:-2], t[2:] - t[:-2]
    off = np.abs(ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]) / np.maximum(np.hypot(*ac.T), 1e-12)
    on = np.einsum("ij,ij->i", ab, t[2:] - t[1:-1]) > 0
    return int(np.count_nonzero(on & (off < tol_m)))


def peer(plan, laps: bool) -> dict:
    from gbnn_mission.path.swath import swept_share, water_m
    from gbnn_mission.pipeline import track_metres
    g = plan.grid
    launch = track_metres(g, plan.missions, plan.launch_latlon)[0]
    res = C.peer_plan(g, launch, laps=laps)
    if "error" in res:
        return res
    chk = C.leg_checks(res["path_m"], g)
    return {"share": swept_share(res["path_m"], water_m(g), g.cell_size), "length_m": res["length_m"],
            "waypoints": res["points"] - 1, "legs_outside": chk["legs_outside"], "legs_in_keepout": chk["legs_in_keepout"]}


def run(png: Path | None) -> dict:
    from gbnn_mission.geo.survey import Survey
    from gbnn_mission.mission.build import MissionOptions
    from gbnn_mission.pipeline import plan_survey
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for name, sfile, ofiles, clear, cell in cases(Path(d)):
            print(f"  {name} ...", file=sys.stderr, flush=True)
            survey = Survey.from_file(sfile, obstacles=ofiles, clearance=clear)
            row = {"survey": name, "cell_m": cell, "designs": {}, "margins": {}}
            kept = None
            for label, opts in designs():
                t0 = time.perf_counter()
                plan = plan_survey(survey, cell_size=cell, options=MissionOptions(depth=3), edges=opts)
                row["designs"][label] = {**judge(plan), "seconds": time.perf_counter() - t0}
                if label == "kept":
                    kept = plan
            for m in (1.0, 2.0):
                plan = plan_survey(survey, cell_size=cell, options=MissionOptions(depth=3), edge_margin=m)
                row["margins"][m] = judge(plan, m)
            minx, miny, maxx, maxy = kept.grid.area_m.bounds
            row["extent_m"] = max(maxx - minx, maxy - miny)
            if C.peer_available():
                row["peer"], row["peer_laps"] = peer(kept, False), peer(kept, True)
            if png is not None:
                from gbnn_mission.report import mapplot
                (png / f"{name.replace(' ', '_').replace('/', '_')}.png").write_bytes(
                    mapplot.render_png(kept.layers))
            rows.append(row)
    return {"rows": rows}


def checks(row: dict) -> dict:
    k = row["designs"]["kept"]
    target = SHARE_SMALL if row["extent_m"] < SMALL_M else SHARE
    out = {f"share >= {target}": k["share"] >= target,
           "legs inside and clear": k["legs_outside"] == 0 and k["legs_in_keepout"] == 0}
    pl, p = row.get("peer_laps"), row.get("peer")
    if pl and "error" not in pl:
        out["share >= peer+laps"] = k["share"] >= pl["share"] - PEER_SHARE_SLACK
        out["length <= peer+laps"] = k["length_m"] <= pl["length_m"]
    if p and "error" not in p and row["survey"] == "lake-bay 4 m":
        out[f"length <= {LAKE_PEER}x peer"] = k["length_m"] <= LAKE_PEER * p["length_m"]
    return out


def fmt(res: dict) -> str:
    labels = [lb for lb, _ in designs()]
    head = "| survey | " + " | ".join(labels) + " | peer | peer + laps | targets |"
    lines = ["Swept share / path km (exported waypoints; share of the survey minus every grown obstacle)\n",
             head, "|" + "---|" * (head.count("|") - 1)]
    for r in res["rows"]:
        cells = [f"{r['designs'][lb]['share']:.5f} / {r['designs'][lb]['length_m'] / 1000:.2f}" for lb in labels]
        for key in ("peer", "peer_laps"):
            p = r.get(key)
            cells.append("-" if not p or "error" in p else f"{p['share']:.5f} / {p['length_m'] / 1000:.2f}")
        ch = checks(r)
        bad = [k for k, v in ch.items() if not v]
        lines.append(f"| {r['survey']} | " + " | ".join(cells) + f" | {'PASS' if not bad else 'FAIL: ' + ', '.join(bad)} |")
    lines.append("\nPath against the peer, waypoints, and what --edge-margin costs (kept design):\n")
    head = ("| survey | kept / peer | kept / peer + laps | waypoints centres / kept (within 1 cm of their neighbours' "
            "line) | margin 1 m: share (legs in margin) | margin 2 m |")
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for r in res["rows"]:
        k, c = r["designs"]["kept"], r["designs"]["centres"]
        p, pl = r.get("peer"), r.get("peer_laps")
        rp = f"{k['length_m'] / p['length_m']:.3f}" if p and "error" not in p else "-"
        rl = f"{k['length_m'] / pl['length_m']:.3f}" if pl and "error" not in pl else "-"
        m = [f"{r['margins'][x]['share']:.4f} ({r['margins'][x]['legs_in_margin']})" for x in (1.0, 2.0)]
        lines.append(f"| {r['survey']} | {rp} | {rl} | {c['waypoints']} / {k['waypoints']} ({k['collinear']}) | {m[0]} | {m[1]} |")
    npass = sum(all(checks(r).values()) for r in res["rows"])
    lines.append(f"\nTargets: {npass}/{len(res['rows'])} surveys PASS" + ("" if npass == len(res["rows"]) else " -> FAIL"))
    if "timing" in res:
        t = res["timing"]
        lines.append(f"\nPlanning time, 2 km square at 2 m (plan_survey, warmed, median of {t['repeat']}, alternate "
                     f"processes): before ({t['base']}) {t['before_s']:.2f} s, now {t['now_s']:.2f} s, ratio "
                     f"{t['ratio']:.2f} (target <= {TIME_RATIO}) {'PASS' if t['ratio'] <= TIME_RATIO else 'FAIL'}; "
                     f"swept share before {t['before_share']}, now {t['now_share']:.4f}")
        if t.get("parts"):
            lines.append("Where the time goes (this tree, the same plan again with its steps timed, median): "
                         + ", ".join(f"{k} {v:.2f} s" for k, v in t["parts"].items()))
    return "\n".join(lines)


CHILD = r"""
import json, sys, time, tempfile
from pathlib import Path
sys.path.insert(0, sys.argv[2])
import _common as C
from gbnn_mission.geo.survey import Survey
import gbnn_mission.pipeline as P
from gbnn_mission.pipeline import plan_survey
with tempfile.TemporaryDirectory() as d:
    s, o = C.survey_files(Path(d), 2000.0, 40)
    survey = Survey.from_file(s, obstacles=[o])
    small = Survey.from_file(C.EXAMPLES / "harbour.survey.geojson", obstacles=[C.EXAMPLES / "harbour.obstacles.geojson"])
    plan_survey(small, cell_size=4)          # warm: kernels loaded, caches filled
    t0 = time.perf_counter()
    plan = plan_survey(survey, cell_size=2.0)
    dt = time.perf_counter() - t0
    parts = {}
    if len(sys.argv) > 3:   # where the time goes: the same plan again, its steps timed
        import gbnn_mission.path.swath as S
        def timed(mod, name, label):
            f = getattr(mod, name)
            def g(*a, **k):
                t = time.perf_counter()
                try:
                    return f(*a, **k)
                finally:
                    parts[label] = parts.get(label, 0.0) + time.perf_counter() - t
            setattr(mod, name, g)
        steps = ((P, "run_planner", "planner"), (P, "complete_edges", "edge stage"),
                 (S, "unswept", "its water left unswept (2 swaths of the track)"),
                 (S, "_extend", "its lane ends"), (S, "_passes", "its passes"),
                 (S, "_insertions", "their insertion"), (P, "measure_swept", "report swept share"))
        for mod, name, label in steps:
            timed(mod, name, label)
        t0 = time.perf_counter()
        plan_survey(survey, cell_size=2.0)
        parts = {"plan": time.perf_counter() - t0, **{lb: parts[lb] for _, _, lb in steps if lb in parts}}
print(json.dumps({"seconds": dt, "share": plan.report.get("swept_share"), "parts": parts}))
"""


def base_revision() -> str:
    """The parent of the commit that added the edge stage (gbnn_mission/path/swath.py)."""
    out = subprocess.run(["git", "-C", str(C.REPO), "log", "--diff-filter=A", "--format=%H", "--",
                          "gbnn_mission/path/swath.py"], capture_output=True, text=True, check=True)
    first = out.stdout.split()[-1]
    return subprocess.run(["git", "-C", str(C.REPO), "rev-parse", "--short", f"{first}~1"],
                          capture_output=True, text=True, check=True).stdout.strip()


def timing(base: str, repeat: int) -> dict:
    """Both sides in alternate child processes (so the machine's load falls on both)."""
    repo = C.REPO
    with tempfile.TemporaryDirectory() as d:
        wt = Path(d) / "base"
        subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach", str(wt), base],
                       check=True, capture_output=True)
        try:
            C.build_kernels(wt)   # its own compiled kernels, from its own sources
            sides = {"before": wt, "now": repo}
            got = {k: [] for k in sides}
            for _ in range(repeat):
                for k, root in sides.items():
                    out = subprocess.run([C.PY, "-c", CHILD, str(root), str(root / "bench"),
                                          *(["parts"] if k == "now" else [])], cwd=root,
                                         capture_output=True, text=True, timeout=900,
                                         env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})
                    if out.returncode:
                        raise RuntimeError(out.stderr[-2000:])
                    got[k].append(json.loads(out.stdout.strip().splitlines()[-1]))
        finally:
            subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(wt)], capture_output=True)
    med = {k: float(np.median([g["seconds"] for g in v])) for k, v in got.items()}
    parts = {k: float(np.median([g["parts"][k] for g in got["now"]])) for k in got["now"][0].get("parts", {})}
    return {"base": base, "repeat": repeat, "before_s": med["before"], "now_s": med["now"],
            "ratio": med["now"] / med["before"], "before_share": got["before"][0]["share"],
            "now_share": got["now"][0]["share"], "parts": parts, "runs": got}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the 2 km planning-time ratio")
    ap.add_argument("--base", default=None, help="the revision before the edge stage, for the time ratio "
                    "(default: the parent of the commit that added gbnn_mission/path/swath.py)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="print [figure, value, target] rows as the last line")
    ap.add_argument("--png", type=Path, metavar="DIR", help="write each kept plan's PNG there")
    args = ap.parse_args(argv)
    if args.png:
        args.png.mkdir(parents=True, exist_ok=True)
    res = run(args.png)
    if not args.quick:
        res["timing"] = timing(args.base or base_revision(), args.repeat)
    print(fmt(res))
    if args.json:
        rows = [[f"swept share {r['survey']}", f"{r['designs']['kept']['share']:.4f}",
                 f">= {SHARE_SMALL if r['extent_m'] < SMALL_M else SHARE}"] for r in res["rows"]]
        if "timing" in res:
            rows.append(["plan 2 km at 2 m, now / before", f"{res['timing']['ratio']:.2f}", f"<= {TIME_RATIO}"])
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
