"""Pictures of a planned survey: ``--png`` (matplotlib, projected metres, scale bar) and
``--html`` (one self-contained file: an inline SVG in projected metres with a few lines of
pan/zoom script; no CDN, no tiles, no network, so it opens offline and cannot go stale)."""

from __future__ import annotations

import html
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from pyproj import CRS, Transformer  # noqa: E402

from gbnn_mission.errors import ExportError  # noqa: E402
from gbnn_mission.export.layers import MapLayers  # noqa: E402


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


def _nice(length: float) -> float:
    """A 1/2/5 x 10^k length near a fifth of ``length``."""
    target = max(length / 5.0, 1e-9)
    k = 10 ** math.floor(math.log10(target))
    return min((m * k for m in (1, 2, 5, 10)), key=lambda v: abs(v - target))


def render_png(layers: MapLayers) -> bytes:
    """The survey, grown obstacles, track and waypoints as PNG bytes."""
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
    for k in layers.keepouts:
        for ext, _ in _rings(pr.geom(k.geometry)):
            ax.fill(*ext.T, color="#e45756", alpha=0.45, zorder=3)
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
    ax.set_title(f"{layers.name}: {len(layers.missions)} mission part(s), red = obstacles grown "
                 "by their clearance", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return buf.getvalue()


_SCRIPT = """
const svg=document.querySelector('svg'),g=svg.querySelector('#view');let s=1,tx=0,ty=0,drag=null;
function upd(){g.setAttribute('transform',`translate(${tx} ${ty}) scale(${s})`);}
svg.addEventListener('wheel',e=>{e.preventDefault();const r=svg.getBoundingClientRect(),
 f=e.deltaY<0?1.25:0.8,x=(e.clientX-r.left)*svg.viewBox.baseVal.width/r.width+svg.viewBox.baseVal.x,
 y=(e.clientY-r.top)*svg.viewBox.baseVal.height/r.height+svg.viewBox.baseVal.y;
 tx=x-(x-tx)*f;ty=y-(y-ty)*f;s*=f;upd();},{passive:false});
svg.addEventListener('mousedown',e=>{drag=[e.clientX,e.clientY];});
window.addEventListener('mouseup',()=>{drag=null;});
window.addEventListener('mousemove',e=>{if(!drag)return;const r=svg.getBoundingClientRect(),
 k=svg.viewBox.baseVal.width/r.width;tx+=(e.clientX-drag[0])*k;ty+=(e.clientY-drag[1])*k;
 drag=[e.clientX,e.clientY];upd();});
document.getElementById('reset').onclick=()=>{s=1;tx=0;ty=0;upd();};
"""


def _path_d(xy: np.ndarray, H: float, close: bool) -> str:
    pts = " L".join(f"{x:.2f},{H - y:.2f}" for x, y in xy)
    return f"M{pts}{' Z' if close else ''}"


def render_html(layers: MapLayers) -> str:
    """A self-contained HTML page: drag to pan, wheel to zoom, hover a waypoint for its item."""
    pr = _Projector(layers)
    survey = pr.geom(layers.survey)
    minx, miny, maxx, maxy = survey.bounds
    W, H = maxx + 0.05 * (maxx - minx), maxy + 0.05 * (maxy - miny)
    pad = 0.05 * max(W, H)
    parts = []
    for ext, holes in _rings(survey):
        d = " ".join(_path_d(r, H, True) for r in [ext, *holes])
        parts.append(f'<path d="{d}" fill="#cfe8ff" fill-rule="evenodd" stroke="#1f5fa8" '
                     'stroke-width="1" vector-effect="non-scaling-stroke"/>')
    for k in layers.keepouts:
        for ext, _ in _rings(pr.geom(k.geometry)):
            parts.append(f'<path d="{_path_d(ext, H, True)}" fill="#e45756" fill-opacity="0.5">'
                         f'<title>{html.escape(k.label)} (+{k.clearance_m:g} m)</title></path>')
    if len(layers.track) >= 2:
        t = pr.xy(layers.track)
        parts.append(f'<path d="{_path_d(t, H, False)}" fill="none" stroke="#333" '
                     'stroke-width="1" vector-effect="non-scaling-stroke"/>')
        parts.append(f'<circle cx="{t[0, 0]:.2f}" cy="{H - t[0, 1]:.2f}" r="{pad / 8:.2f}" '
                     'fill="gold" stroke="#000"><title>launch</title></circle>')
    r = max(W, H) / 600
    for part, seq, cmd, lat, lon, z in layers.waypoint_rows():
        x, y = pr.xy([(lon, lat)])[0]
        parts.append(f'<circle cx="{x:.2f}" cy="{H - y:.2f}" r="{r:.2f}" fill="#2ca02c"><title>'
                     f'part {part} item {seq}: {lat:.7f}, {lon:.7f}, z {z:g} m</title></circle>')
    bar = _nice(maxx - minx)
    svg = (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="{-pad:.1f} {-pad:.1f} '
           f'{W + 2 * pad:.1f} {H + 2 * pad:.1f}" style="width:100%;height:85vh;background:#f4f4f4">'
           f'<g id="view">{"".join(parts)}</g>'
           f'<line x1="0" y1="{H + pad / 2:.1f}" x2="{bar:.1f}" y2="{H + pad / 2:.1f}" '
           f'stroke="#000" stroke-width="{pad / 10:.2f}"/><text x="{bar / 2:.1f}" '
           f'y="{H + pad / 3:.1f}" font-size="{pad / 4:.1f}" text-anchor="middle">{bar:g} m</text></svg>')
    title = html.escape(layers.name)
    return (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{title}</title></head>"
            f"<body style='font-family:sans-serif'><h3>{title} &mdash; EPSG:{layers.epsg}, metres "
            f"from {pr.e0:.0f} E {pr.n0:.0f} N</h3><p>Drag to pan, wheel to zoom, hover for "
            f"details. <button id='reset'>reset view</button></p>{svg}<script>{_SCRIPT}</script>"
            "</body></html>\n")
