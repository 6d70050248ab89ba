"""``plan --html``: the planned survey drawn over an OpenStreetMap basemap, in ONE file.

The page inlines Leaflet (``gbnn_mission/static/leaflet``, its images as data URIs), the
package's map script (``static/gbnnmap.js``) and the plan's layers as JSON, so it can be e-mailed
and opened from a USB stick: the only requests it makes are for the tiles (OSM's, or those of
``--html-tiles``: :mod:`gbnn_mission.report.tiles`). Offline the tiles fail and the map stays
grey; the survey, islands, obstacles (grown and as given), the track, the waypoints and the
launch point are all still drawn from the inline data. OSM refuses tiles to a page opened from
a file (no Referer): ``gbnn-mission view FILE.html`` serves it on 127.0.0.1, and the page says so.

A fleet plan (``plan --vehicles N``) passes its vehicles' layers: each vehicle's area, track,
waypoints and launch point are drawn in its own colour (the PNG's), with a legend row and a
layer-control entry per vehicle.

Coordinates in :class:`MapLayers` are WGS84 lon/lat; Leaflet wants [lat, lon], which the script
swaps (GeoJSON keeps lon, lat).
"""

from __future__ import annotations

import base64
import html
import json
import re
from functools import cache
from importlib import resources

from shapely.geometry import mapping
from shapely.geometry.base import BaseGeometry

from gbnn_mission.errors import ExportError
from gbnn_mission.export.layers import MapLayers
from gbnn_mission.report.causes import colour
from gbnn_mission.report.tiles import REFERRER_POLICY, Basemap


def _static(name: str) -> bytes:
    return (resources.files("gbnn_mission") / "static" / name).read_bytes()


@cache
def leaflet_js() -> str:
    """Leaflet's leaflet.js, without its source-map comment (the .map is not shipped)."""
    return re.sub(r"\n//# sourceMappingURL=\S+\s*$", "\n", _static("leaflet/leaflet.js").decode())


@cache
def leaflet_css_inline() -> str:
    """Leaflet's CSS with its images (layer-control icon, default marker) as data URIs: a page
    holding it needs no image files beside it."""
    def data_uri(m: re.Match) -> str:
        raw = _static(f"leaflet/images/{m.group(1)}")
        return f"url(data:image/png;base64,{base64.b64encode(raw).decode()})"

    return re.sub(r"url\(images/([\w.-]+\.png)\)", data_uri, _static("leaflet/leaflet.css").decode())


@cache
def map_js() -> str:
    """The package's map helpers (``GbnnMap``), shared with the service's live page."""
    return _static("gbnnmap.js").decode()


def _geo(g: BaseGeometry | None) -> dict | None:
    return None if g is None or g.is_empty else mapping(g)


def _launch(layers: MapLayers) -> list[float] | None:
    launch = list(layers.track[0]) if layers.track else None
    if launch is None and layers.missions and layers.missions[0].items:
        home = layers.missions[0].items[0]
        launch = [home.lon, home.lat]
    return launch


def _waypoints(layers: MapLayers) -> list[dict]:
    return [{"part": part, "seq": seq, "command": _command_name(cmd), "lat": lat, "lon": lon, "z": z}
            for part, seq, cmd, lat, lon, z in layers.waypoint_rows()]


def waypoint_count(layers: MapLayers) -> int:
    """The NAV_WAYPOINT items of every part, a later part's first (where the previous one
    ended) counted once: the count the fleet report and ``plan`` print."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    n = sum(1 for m in layers.missions for it in m.items[1:]
            if it.command == mavlink.MAV_CMD_NAV_WAYPOINT)
    return n - max(len(layers.missions) - 1, 0)


def vehicle_data(v) -> dict:
    """One fleet vehicle as the page draws it: ``v`` has ``number``, ``colour``, ``area``
    (lon/lat), ``layers`` (its :class:`MapLayers`) and optionally ``launch_delay_s`` and
    ``duration_s`` (gbnn_mission/fleet/report.py ``VehicleLayer``)."""
    duration = getattr(v, "duration_s", None)
    return {
        "number": int(v.number), "colour": str(v.colour), "area": _geo(v.area),
        "track": [list(p) for p in v.layers.track],
        "waypoints": _waypoints(v.layers),
        "launch": _launch(v.layers),
        "waypoint_count": waypoint_count(v.layers),
        "parts": len(v.layers.missions),
        "launch_delay_s": float(getattr(v, "launch_delay_s", 0.0) or 0.0),
        "duration_s": None if duration is None else float(duration),
    }


def plan_data(layers: MapLayers, *, vehicles=()) -> dict:
    """What the page draws, as JSON-ready values (GeoJSON geometries, lon/lat); ``vehicles``
    (a fleet's per-vehicle layers, see :func:`vehicle_data`) under ``"vehicles"``. With
    vehicles, each has its own launch point and the layers' own (the first vehicle's) is
    left out.

    Raises :class:`ExportError` when the layers have no survey to draw.
    """
    if layers.survey is None or layers.survey.is_empty:
        raise ExportError(f"{layers.name}: the map layers have no survey area to draw")
    fleet = [vehicle_data(v) for v in vehicles]
    return {
        "name": layers.name, "epsg": layers.epsg,
        "survey": _geo(layers.survey),
        "keepouts": [{"label": k.label, "clearance_m": k.clearance_m, "grown": _geo(k.geometry),
                      "raw": _geo(k.source), "cause": k.cause, "colour": colour(k.cause)}
                     for k in layers.keepouts],
        "track": [list(p) for p in layers.track],
        "waypoints": _waypoints(layers),
        "launch": None if fleet else _launch(layers),
        "parts": len(layers.missions),
        "vehicles": fleet,
        # the water the swath leaves (docs/swath.md), drawn in a strong colour
        "unswept": _geo(layers.unswept), "swept_share": layers.swept_share,
    }


def _command_name(cmd: int) -> str:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    entry = mavlink.enums["MAV_CMD"].get(int(cmd))
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(cmd)


def _script_json(value) -> str:
    # inside <script>: no "</script>" or "<!--" may appear, whatever the labels hold
    return json.dumps(value, allow_nan=False, separators=(",", ":")).replace("<", "\\u003c")


def live_page(page: str, basemap: Basemap) -> str:
    """The service's live page ``page`` (static/service.html, served by
    gbnn_mission/service/api.py) over ``basemap``'s tiles: its tile JSON and attribution filled in."""
    tiles = _script_json(basemap.page_json())
    return (page.replace('<script type="application/json" id="gbnn-tiles">{}</script>',
                         f'<script type="application/json" id="gbnn-tiles">{tiles}</script>', 1)
                .replace('<span id="basemap">&copy; OpenStreetMap contributors</span>',
                         f'<span id="basemap">{html.escape(basemap.attribution)}</span>', 1))


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="referrer" content="{referrer}">
<title>{title}</title>
<style>{leaflet_css}</style>
<style>
html, body {{ margin: 0; height: 100%; font: 13px system-ui, sans-serif; }}
body {{ display: flex; flex-direction: column; }}
header {{ padding: 6px 10px; border-bottom: 1px solid #aaa; }}
#map {{ flex: 1; background: #d4d4d4; }}
</style></head>
<body>
<header><b>{title}</b> &mdash; {summary}. Basemap {attribution} when online
(offline it stays grey; the plan is drawn from this file). Hover a waypoint or obstacle for details.</header>
<div id="map"></div>
<script type="application/json" id="gbnn-tiles">{tiles}</script>
<script>{leaflet_js}</script>
<script>{map_js}</script>
<script>
"use strict";
const DATA = {data};
const map = GbnnMap.baseMap("map");
window.gbnnMap = {{counts: GbnnMap.drawPlan(map, DATA), map: map}};
</script>
</body></html>
"""


def _fleet_summary(fleet: list[dict]) -> str:
    n_wp = sum(v["waypoint_count"] for v in fleet)
    text = f"{len(fleet)} vehicles, each in its own colour, {n_wp} waypoint(s) in all"
    if all(v["duration_s"] is not None for v in fleet):
        last = max(v["launch_delay_s"] + v["duration_s"] for v in fleet)
        text += f", the last done about {last / 60:.0f} min after the first launch"
    return text


def render_html(layers: MapLayers, *, vehicles=(), basemap: Basemap | None = None) -> str:
    """The plan as one self-contained HTML page over a basemap (see the module doc).

    Parameters: ``layers`` to draw; ``vehicles`` a fleet's per-vehicle layers (each with
    ``number``, ``colour``, ``area`` in lon/lat, ``layers`` its :class:`MapLayers`, optionally
    ``launch_delay_s`` and ``duration_s``: gbnn_mission/fleet/report.py ``VehicleLayer``), each
    drawn in its colour over ``layers`` (then the survey and obstacles); ``basemap`` the tile
    source (default OpenStreetMap's; ``Basemap.from_options(url, attribution)`` checks a user's
    URL template).
    Raises :class:`ExportError` when the layers have no survey.

    >>> page = render_html(plan.layers)              # doctest: +SKIP
    >>> Path("harbour.html").write_text(page)        # doctest: +SKIP
    >>> page = render_html(base_layers(fp), vehicles=vehicle_layers(fp))  # doctest: +SKIP
    """
    basemap = basemap or Basemap()
    data = plan_data(layers, vehicles=vehicles)
    n_wp = len(data["waypoints"])
    what = (_fleet_summary(data["vehicles"]) if data["vehicles"] else
            f"{data['parts']} mission part(s), {n_wp} waypoint(s)")
    summary = (f"{what}, {len(data['keepouts'])} obstacle(s) and island(s) grown by their clearance"
               + (f", {100 * layers.swept_share:.2f}% of the navigable water swept"
                  if layers.swept_share is not None else "")
               + (f", planned in EPSG:{layers.epsg}" if layers.epsg else ""))
    return _PAGE.format(title=html.escape(layers.name), summary=html.escape(summary),
                        referrer=REFERRER_POLICY, attribution=html.escape(basemap.attribution),
                        tiles=_script_json(basemap.page_json()),
                        leaflet_css=leaflet_css_inline(), leaflet_js=leaflet_js(), map_js=map_js(),
                        data=_script_json(data))
