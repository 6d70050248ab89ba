"""GeoJSON and JSON views of a grid's covered cells, a survey, missions and tracks, as the
service's API and live page serve them (gbnn_mission/service/runner.py)."""

from __future__ import annotations

import numpy as np
from shapely.geometry import mapping

from gbnn_mission.mission.items import Mission


def covered_runs(survey_grid, covered: np.ndarray, limit: int = 200_000) -> dict:
    """Covered cells as polygons, each row's consecutive cells merged into one rectangle."""
    feats = []
    s = survey_grid.cell_size
    for y in range(covered.shape[0]):
        row = covered[y]
        if not row.any():
            continue
        d = np.diff(np.concatenate([[0], row.view(np.int8), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        for a, b in zip(starts, ends):
            u = np.array([a, b, b, a, a], float) * s
            v = np.array([y, y, y + 1, y + 1, y], float) * s
            e, n = survey_grid.frame.from_grid(u, v)
            lon, lat = survey_grid.metres_to_lonlat(e, n)
            feats.append(np.column_stack([lon, lat]).round(8).tolist())
            if len(feats) >= limit:
                break
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "MultiPolygon",
                                                           "coordinates": [[r] for r in feats]}}
    ] if feats else []}


def mission_line(mission: Mission | None, from_seq: int = 1) -> dict:
    """The positioned items of ``mission`` from ``from_seq`` on, as a LineString."""
    if mission is None:
        return {"type": "FeatureCollection", "features": []}
    pts = [[it.lon, it.lat] for it in mission.items[max(1, from_seq):] if it.has_position]
    if len(pts) < 2:
        return {"type": "FeatureCollection", "features": []}
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"items": len(mission)}, "geometry": {"type": "LineString", "coordinates": pts}}]}


def track_line(track, max_points: int = 5000) -> dict:
    """Track fixes (t, lon, lat, z) as a LineString, thinned to ``max_points``."""
    if len(track) < 2:
        return {"type": "FeatureCollection", "features": []}
    step = max(1, len(track) // max_points)
    pts = [[p[1], p[2]] for p in track[::step]]
    if pts[-1] != [track[-1][1], track[-1][2]]:
        pts.append([track[-1][1], track[-1][2]])
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"fixes": len(track)}, "geometry": {"type": "LineString", "coordinates": pts}}]}


def survey_layer(survey_grid) -> dict:
    """The survey area and its grown obstacles (keep-outs), in lon/lat."""
    feats = [{"type": "Feature", "properties": {"kind": "survey"}, "geometry": mapping(survey_grid.survey.area)}]
    for k in survey_grid.keepouts:
        feats.append({"type": "Feature", "properties": {"kind": "keepout", "name": k.label, "clearance_m": k.clearance_m},
                      "geometry": mapping(survey_grid.geometry_to_lonlat(k.geometry))})
    return {"type": "FeatureCollection", "features": feats}


def mission_items(mission: Mission | None) -> list[dict]:
    """Every item of ``mission`` as a dict of its MISSION_ITEM_INT fields."""
    if mission is None:
        return []
    return [{"seq": it.seq, "frame": it.frame, "command": it.command, "param1": it.param1, "param2": it.param2,
             "param3": it.param3, "param4": it.param4, "lat": it.lat, "lon": it.lon, "z": it.z}
            for it in mission.items]


def status_position(st) -> dict:
    """Where a vehicle is and what it does, from its reported status ``st``
    (a :class:`~gbnn_mission.transport.VehicleStatus`), as the service's status JSON shows it."""
    return {"lat": st.lat, "lon": st.lon, "z": st.z, "heading_deg": st.heading_deg,
            "mode": st.mode_name if st.mode is not None else None, "armed": st.armed,
            "mission_seq": st.mission_seq, "mission_state": st.mission_state}


def tagged(collection: dict, **props) -> dict:
    """``collection``'s features with ``props`` added to each (a fleet's per-vehicle layers)."""
    return {"type": "FeatureCollection", "features": [
        {**f, "properties": {**f.get("properties", {}), **props}} for f in collection.get("features", [])]}


def merged(collections) -> dict:
    """One FeatureCollection of every feature of ``collections``."""
    return {"type": "FeatureCollection", "features": [f for c in collections for f in c.get("features", [])]}
