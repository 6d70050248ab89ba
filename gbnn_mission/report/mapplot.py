"""Pictures of a planned survey: ``--png`` (matplotlib, projected metres, scale bar). The
``--html`` page (Leaflet over an OpenStreetMap basemap, one self-contained file) is
:mod:`gbnn_mission.report.webmap`; ``render_html`` is re-exported here for the callers of old."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from pyproj import CRS, Transformer  # noqa: E402

from gbnn_mission.errors import ExportError  # noqa: E402
from gbnn_mission.export.layers import MapLayers  # noqa: E402
from gbnn_mission.report.webmap import render_html  # noqa: E402, F401


class _Projector:
    """lon/lat -> metres from the survey's south-west corner, in the layers' CRS."""

    def __init__(self, layers: MapLayers):
        if layers.epsg is None:
            raise ExportError(f"{layers.name}: the layers carry no EPSG code to draw in metres")
        self.t = Transformer.from_crs(CRS.from_epsg(4326), CRS.from_epsg(layers.epsg), always_xy=True)
        e, n = self.t.transform(*np.asarray(layers.survey.exterior.coords
                                            if layers.survey.geom_type == "Polygon"
                                            else layers.survey.convex_hull.exterior.coords).T)
        self.e0, self.n0 = float(np.min(e)), float(np.min(n))

    def xy(self, coords) -> np.ndarray:
        c = np.asarray(coords, float).reshape(-1, 2)
        e, n = self.t.transform(c[:, 0], c[:, 1])
        return np.column_stack([np.asarray(e) - self.e0, np.asarray(n) - self.n0])

    def geom(self, g):
        return shapely.transform(g, self.xy)


def _rings(g):
    for p in shapely.get_parts(g):
        if p.geom_type == "Polygon":
            yield np.asarray(p.exterior.coords), [np.asarray(r.coords) for r in p.interiors]


def _area(ax, geom, *, label: str, **style) -> None:
    """Draw the polygons of ``geom`` with their holes (one legend entry)."""
    from shapely.plotting import patch_from_polygon
    first = True
    for p in shapely.get_parts(geom):
        if p.geom_type == "Polygon" and not p.is_empty:
            ax.add_patch(patch_from_polygon(p, label=label if first else None, **style))
            first = False


def _nice(length: float) -> float:
    """A 1/2/5 x 10^k length near a fifth of ``length``."""
    target = max(length / 5.0, 1e-9)
    k = 10 ** math.floor(math.log10(target))
    return min((m * k for m in (1, 2, 5, 10)), key=lambda v: abs(v - target))


def render_png(layers: MapLayers, *, vehicles=()) -> bytes:
    """The survey, grown obstacles, track and waypoints as PNG bytes. ``vehicles``: a fleet's
    per-vehicle layers (each with ``number``, ``colour``, ``area`` in lon/lat and ``layers``, a
    :class:`MapLayers` of its track: gbnn_mission/fleet/report.py ``VehicleLayer``), each drawn
    in its colour: its area shaded, its track and its launch point."""
    import io

    pr = _Projector(layers)
    survey = pr.geom(layers.survey)
    minx, miny, maxx, maxy = survey.bounds
    w, h = maxx - minx, maxy - miny
    fig, ax = plt.subplots(figsize=(10, max(3.0, 10 * h / max(w, 1e-9))))
    for ext, holes in _rings(survey):
        ax.fill(*ext.T, color="#cfe8ff", zorder=0)
        for r in holes:
            ax.fill(*r.T, color="#d9c9a3", zorder=1)
        ax.plot(*ext.T, color="#1f5fa8", lw=1.2, zorder=2)
    from gbnn_mission.report.causes import colour, legend_label
    causes = {getattr(k, "cause", "obstacle") for k in layers.keepouts} - {"island"}
    labelled = set() if causes - {"obstacle"} else {"obstacle"}  # a legend by cause when there are causes
    for k in layers.keepouts:
        cause = getattr(k, "cause", "obstacle")
        for ext, _ in _rings(pr.geom(k.geometry)):
            label = None if cause in labelled or cause == "island" else legend_label(cause)
            labelled.add(cause)
            ax.fill(*ext.T, color=colour(cause), alpha=0.45, zorder=3, label=label)
    for v in vehicles:  # areas under the islands (zorder 1), tracks over the obstacles
        for ext, _ in _rings(pr.geom(v.area)):
            ax.fill(*ext.T, color=v.colour, alpha=0.22, lw=0, zorder=0.5)
        if len(v.layers.track) >= 2:
            t = pr.xy(v.layers.track)
            ax.plot(*t.T, color=v.colour, lw=0.8, zorder=4, label=f"vehicle {v.number}")
            ax.plot(*t[0], marker="o", color=v.colour, mec="k", ms=7, ls="none", zorder=6)
    if layers.swath is not None and not layers.swath.is_empty:
        _area(ax, pr.geom(layers.swath), fc="#7fc97f", alpha=0.45, lw=0, zorder=2.5,
              label="water swept (track + half a spacing each side)")
    if layers.unswept is not None and not layers.unswept.is_empty:
        # strong and outlined: a sliver a few centimetres wide still shows
        _area(ax, pr.geom(layers.unswept), fc="#ff00cc", ec="#ff00cc", lw=1.5, zorder=3.5,
              label="water left unswept")
    if len(layers.track) >= 2:
        t = pr.xy(layers.track)
        ax.plot(*t.T, color="#333", lw=0.6, zorder=4, label="track")
        ax.plot(*t[0], marker="o", color="gold", mec="k", ms=8, ls="none", zorder=6, label="launch")
    wp = [(lon, lat) for _, _, _, lat, lon, _ in layers.waypoint_rows()]
    if wp:
        ax.plot(*pr.xy(wp).T, "o", ms=2, color="#2ca02c", zorder=5, label=f"{len(wp)} waypoints")
    bar = _nice(w)
    x0, y0 = minx + 0.05 * w, miny - 0.06 * max(h, 1)
    ax.plot([x0, x0 + bar], [y0, y0], color="k", lw=3, solid_capstyle="butt")
    ax.text(x0 + bar / 2, y0, f"{bar:g} m", ha="center", va="bottom", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlabel(f"east (m) from {pr.e0:.0f} E, EPSG:{layers.epsg}")
    ax.set_ylabel(f"north (m) from {pr.n0:.0f} N")
    what = f"{len(vehicles)} vehicles" if vehicles else f"{len(layers.missions)} mission part(s)"
    swept = "" if layers.swept_share is None else f", {100 * layers.swept_share:.2f}% of the water swept"
    ax.set_title(f"{layers.name}: {what}{swept}, red = obstacles grown by their clearance", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return buf.getvalue()
