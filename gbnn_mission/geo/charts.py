"""Obstacle layers in any vector format GDAL reads (pyogrio), and charts' object classes.

GeoJSON, KML and QGC ``.plan`` keep their own readers (geo/geojson.py, geo/kml.py,
geo/qgcfence.py: their messages name features and positions). Every other file given to
``--obstacles`` is read with pyogrio (GDAL/OGR): Shapefile, GeoPackage, FlatGeobuf, GML, an
electronic navigational chart (S-57, ``.000``)... each layer, reprojected to WGS84 lon/lat from the
layer's own CRS (a layer without one is refused: its coordinates mean nothing).

A chart (an S-57 file, or any file whose layers are S-57 object classes, as an ENC exported to a
GeoPackage keeps them) gives the hazards a vehicle must keep clear of, by class (IHO S-57
Appendix A, the object catalogue):

- ``LNDARE`` land area, ``UWTROC`` underwater / awash rock, ``WRECKS`` wrecks, ``OBSTRN``
  obstructions: all of them;
- ``DEPARE`` depth areas whose shallow limit ``DRVAL1`` (metres) is above ``keel_safe_depth`` (the
  vehicle's depth plus its under-keel margin): water the vehicle cannot sail at its depth; and
  those without a ``DRVAL1`` (nothing says they are deep enough).

Every other class (soundings, buoys, the coverage...) is left out, and :class:`ChartRead` says which
classes were taken and how many features each. A chart with none of them is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import shapely
from pyproj import CRS, Transformer

from gbnn_mission.errors import GeometryError, InputError
from gbnn_mission.geo.features import Feature

#: the S-57 object classes taken as hazards, with what each is (for messages and the map's legend)
HAZARD_CLASSES = {"LNDARE": "land", "UWTROC": "rock", "WRECKS": "wreck", "OBSTRN": "obstruction",
                  "DEPARE": "shallow depth area"}
#: GDAL's S-57 open options: multipoints split into points (one rock each), soundings' depths kept
S57_OPTIONS = {"SPLIT_MULTIPOINT": "ON", "ADD_SOUNDG_DEPTH": "ON"}
WGS84 = CRS.from_epsg(4326)


@dataclass(frozen=True)
class ChartRead:
    """The obstacle features of one vector file; ``taken``: S-57 class -> features taken (empty
    for a plain layer file); ``layers``: the layers read."""
    features: tuple[Feature, ...]
    taken: dict
    layers: tuple[str, ...]

    def describe(self, name: str) -> str:
        if not self.taken:
            return f"{name}: {len(self.features)} obstacle(s) from layer(s) {', '.join(self.layers)}"
        classes = ", ".join(f"{c} {n}" for c, n in self.taken.items())
        return f"{name}: chart classes taken: {classes}"


def _open_options(path: Path) -> dict:
    return S57_OPTIONS if path.suffix.lower() == ".000" or path.suffix[1:].isdigit() else {}


def read_vector(path: str | Path, *, keel_safe_depth: float) -> ChartRead:
    """The obstacles of the vector file ``path`` (every layer; a chart's hazard classes only).

    ``keel_safe_depth`` (m): a chart's depth areas shallower than this are taken.

    Raises:
        InputError: unreadable file, no layers, or a chart with none of the hazard classes.
        GeometryError: a layer without a CRS, or coordinates that are not where its CRS says.
    """
    import pyogrio  # GDAL: only when such a file is read
    from pyogrio.errors import DataSourceError

    path = Path(path)
    opts = _open_options(path)
    try:
        layers = [str(n) for n, _ in pyogrio.list_layers(path)]
    except (DataSourceError, OSError, ValueError) as err:
        raise InputError(f"{path}: not a vector file GDAL can read ({str(err).splitlines()[0]}); obstacle "
                         f"layers are GeoJSON, KML, Shapefile, GeoPackage, S-57 (.000) or another OGR format") from err
    if not layers:
        raise InputError(f"{path}: no layers in it")
    # in HAZARD_CLASSES' order, as the message lists them (an S-57 cell's layers come by class code)
    chart = sorted((n for n in layers if n.upper() in HAZARD_CLASSES), key=lambda n: list(HAZARD_CLASSES).index(n.upper()))
    is_chart = bool(opts) or bool(chart)
    if is_chart and not chart:
        raise InputError(f"{path}: a chart with none of the hazard classes {', '.join(HAZARD_CLASSES)} "
                         f"(its layers: {', '.join(layers[:12])}{'...' if len(layers) > 12 else ''}); nothing "
                         f"to keep clear of in it")
    feats: list[Feature] = []
    taken: dict[str, int] = {}
    for layer in (chart if is_chart else layers):
        cls = layer.upper() if is_chart else None
        where = None
        if cls == "DEPARE":
            # a depth area without a shallow limit is taken too: nothing says it is deep enough
            where = f"DRVAL1 < {float(keel_safe_depth)!r} OR DRVAL1 IS NULL"
        got = _read_layer(path, layer, where=where, options=opts)
        if cls is not None:
            taken[cls] = len(got)
        for i, (geom, props) in enumerate(got):
            name = props.get("OBJNAM") or props.get("name") or props.get("NAME")
            label = f"{path.name}, {layer} feature {i}" + (f" ({name!r})" if name else "")
            cause = f"{cls} ({HAZARD_CLASSES[cls]})" if cls else "obstacle"
            feats.append(Feature(geom, label, {**props, "role": "obstacle", "cause": cause,
                                               **({"name": str(name)} if name else {})}))
    if not feats and not is_chart:
        raise InputError(f"{path}: no features in its layer(s) {', '.join(layers)}")
    return ChartRead(tuple(feats), taken, tuple(chart if is_chart else layers))


def _read_layer(path: Path, layer: str, *, where: str | None, options: dict) -> list[tuple]:
    """(lon/lat geometry, properties) of every feature of ``layer`` with a geometry."""
    from pyogrio import raw
    from pyogrio.errors import DataLayerError, DataSourceError, FieldError

    try:
        meta, _, wkb, fields = raw.read(path, layer=layer, where=where, **options)
    except FieldError as err:  # a DEPARE without DRVAL1: no shallow limit to compare
        raise InputError(f"{path}, layer {layer}: {str(err).splitlines()[0]}") from err
    except (DataSourceError, DataLayerError, OSError, ValueError) as err:
        raise InputError(f"{path}, layer {layer}: unreadable ({str(err).splitlines()[0]})") from err
    if wkb is None or len(wkb) == 0:
        return []
    crs = meta.get("crs")
    if not crs:
        raise GeometryError(f"{path}, layer {layer}: no coordinate reference system; give the file one "
                            f"(a Shapefile's .prj) or reproject it to WGS84 lon/lat (EPSG:4326)")
    geoms = shapely.from_wkb(wkb)
    src = CRS.from_user_input(crs)
    if not src.equals(WGS84, ignore_axis_order=True):
        t = Transformer.from_crs(src, WGS84, always_xy=True)
        geoms = shapely.transform(geoms, lambda xy: _stack(t.transform(xy[:, 0], xy[:, 1])))
    names = list(meta.get("fields", []))
    out = []
    for i, g in enumerate(geoms):
        if g is None or g.is_empty:
            continue
        minx, miny, maxx, maxy = g.bounds
        if not all(math.isfinite(v) for v in (minx, miny, maxx, maxy)) or abs(minx) > 180 or abs(maxx) > 180 \
                or abs(miny) > 90 or abs(maxy) > 90:
            raise GeometryError(f"{path}, layer {layer}, feature {i}: coordinates ({minx:g}, {miny:g}) are not "
                                f"on the Earth in its CRS ({src.name}): is the file's CRS right?")
        if not g.is_valid:
            g = shapely.make_valid(g)
        out.append((g, {n: _plain(fields[k][i]) for k, n in enumerate(names)}))
    return out


def _stack(xy):
    import numpy as np
    return np.column_stack(xy)


def _plain(v):
    """A field value as JSON-able Python (numpy scalars, bytes; a null read as NaN: None)."""
    if hasattr(v, "item"):
        v = v.item()
    if isinstance(v, bytes):
        v = v.decode(errors="replace")
    if isinstance(v, float) and math.isnan(v):
        return None
    return v
