"""A bathymetry raster (GeoTIFF, BAG, any raster GDAL reads; rasterio): depths under the survey,
and the water a vehicle cannot sail as no-go areas.

Only the window of the raster under the survey is read (a million-cell grid is 4 MB of float32).
Depths are metres, positive down, once read: a raster of depths (positive down) or of elevations
(negative up, as most DEMs and BAGs) is told apart from the values under the survey (95 % of them
on one side of 0), and said; a raster with both (land and water in an elevation model, or a
depth grid with drying heights) needs ``positive_down`` given (``--bathymetry-positive-down`` /
``--no-bathymetry-positive-down``). Cells without data are no-go too: nothing says it is water.

>>> b = Bathymetry.from_file("depths.tif", area_lonlat=survey.area)      # doctest: +SKIP
>>> b.sign, b.depth_at(147.33, -42.88)
('positive down (detected: 100% of the cells under the survey are >= 0)', 12.5)
>>> [o.cause for o in b.no_go(min_depth=5.0, max_depth=None, clearance_m=0)]
['shallow water']
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from pyproj import CRS, Transformer
from shapely.geometry.base import BaseGeometry

from gbnn_mission.errors import GeometryError, InputError, ParameterError

#: the share of the cells under the survey on one side of 0 that decides the sign
SIGN_SHARE = 0.95
WGS84 = CRS.from_epsg(4326)


@dataclass(frozen=True)
class NoGo:
    """A no-go area in lon/lat, its cause ("shallow water", "beyond --max-depth", "no depth data")
    and a label for messages."""
    geometry: BaseGeometry
    cause: str
    label: str


@dataclass(frozen=True)
class Bathymetry:
    """Depths (m, positive down, NaN: no data) of the raster window under a survey, with the
    window's affine ``transform`` (rasterio's) and ``crs``; ``sign`` says how the values were read."""
    depth: np.ndarray
    transform: object
    crs: CRS
    name: str
    sign: str
    _to_raster: Transformer = field(repr=False, compare=False)
    _to_ll: Transformer = field(repr=False, compare=False)

    @classmethod
    def from_file(cls, path: str | Path, *, area_lonlat: BaseGeometry,
                  positive_down: bool | None = None) -> "Bathymetry":
        """Read the depths of raster ``path`` under ``area_lonlat`` (the survey, lon/lat).

        Raises:
            InputError: unreadable file; a raster that does not cover the survey; values whose sign
                cannot be told (with ``positive_down`` None).
            GeometryError: a raster without a CRS.
        """
        import rasterio
        from rasterio.errors import RasterioError
        from rasterio.windows import from_bounds

        path = Path(path)
        try:
            ds = rasterio.open(path)
        except (RasterioError, OSError) as err:
            raise InputError(f"--bathymetry {path}: not a raster GDAL can read ({str(err).splitlines()[0]})") from err
        with ds:
            if ds.crs is None:
                raise GeometryError(f"--bathymetry {path}: the raster has no coordinate reference system; give it "
                                    f"one (e.g. gdal_edit.py -a_srs EPSG:32755) and try again")
            crs = CRS.from_user_input(ds.crs.to_wkt())
            to_r = Transformer.from_crs(WGS84, crs, always_xy=True)
            to_ll = Transformer.from_crs(crs, WGS84, always_xy=True)
            area_r = shapely.transform(area_lonlat, lambda xy: np.column_stack(to_r.transform(xy[:, 0], xy[:, 1])))
            minx, miny, maxx, maxy = area_r.bounds
            b = ds.bounds
            if not all(math.isfinite(v) for v in (minx, miny, maxx, maxy)) or \
                    minx < b.left or maxx > b.right or miny < b.bottom or maxy > b.top:
                raise InputError(f"--bathymetry {path}: the raster ({b.left:.1f}..{b.right:.1f}, {b.bottom:.1f}.."
                                 f"{b.top:.1f} in {crs.name}) does not cover the survey ({minx:.1f}..{maxx:.1f}, "
                                 f"{miny:.1f}..{maxy:.1f}); give a raster of the whole survey area")
            win = from_bounds(minx, miny, maxx, maxy, transform=ds.transform)
            win = win.round_offsets(op="floor").round_lengths(op="ceil")
            band = ds.read(1, window=win, masked=True, boundless=False)
            transform = ds.window_transform(win)
        depth = np.ma.filled(band.astype(np.float32), np.nan)
        valid = depth[np.isfinite(depth)]
        if valid.size == 0:
            raise InputError(f"--bathymetry {path}: no depth data under the survey (every cell is nodata)")
        pos, neg = float(np.mean(valid >= 0)), float(np.mean(valid <= 0))
        if positive_down is None:
            if pos >= SIGN_SHARE and pos >= neg:
                positive_down, how = True, f"detected: {100 * pos:.0f}% of the cells under the survey are >= 0"
            elif neg >= SIGN_SHARE:
                positive_down, how = False, f"detected: {100 * neg:.0f}% of the cells under the survey are <= 0"
            else:
                raise InputError(f"--bathymetry {path}: cannot tell depths (positive down) from elevations "
                                 f"(negative up): {100 * pos:.0f}% of the values under the survey are >= 0 and "
                                 f"{100 * neg:.0f}% <= 0; say which with --bathymetry-positive-down or "
                                 f"--no-bathymetry-positive-down")
        else:
            how = "as given"
        if not positive_down:
            np.negative(depth, out=depth)
        sign = f"{'positive down (depths)' if positive_down else 'negative up (elevations)'} ({how})"
        return cls(depth, transform, crs, path.name, sign, to_r, to_ll)

    def depth_at(self, lon: float, lat: float) -> float:
        """The depth (m, positive down) of the cell under (lon, lat); NaN without data or outside."""
        x, y = self._to_raster.transform(lon, lat)
        col, row = ~self.transform @ (x, y)
        r, c = int(math.floor(row)), int(math.floor(col))
        if 0 <= r < self.depth.shape[0] and 0 <= c < self.depth.shape[1]:
            return float(self.depth[r, c])
        return math.nan

    def depth_range(self) -> tuple[float, float]:
        """The shallowest and deepest depth of the window (m)."""
        return float(np.nanmin(self.depth)), float(np.nanmax(self.depth))

    def no_go(self, *, min_depth: float, max_depth: float | None) -> list[NoGo]:
        """The window's cells shallower than ``min_depth``, deeper than ``max_depth`` (if given), and
        without data, as polygons in lon/lat (pixel outlines, rasterio.features.shapes, grown by a
        pixel and simplified within one: each covers all its cells), one :class:`NoGo` per cause
        that has any."""
        from rasterio import features

        d = self.depth
        causes = [("shallow water", d < min_depth,
                   f"{self.name}: shallower than {min_depth:g} m"),
                  ("no depth data", ~np.isfinite(d), f"{self.name}: no depth data")]
        if max_depth is not None:
            causes.insert(1, ("beyond --max-depth", d > max_depth, f"{self.name}: deeper than {max_depth:g} m"))
        out = []
        for cause, mask, label in causes:
            if not mask.any():
                continue
            m = mask.astype(np.uint8)
            polys = [shapely.geometry.shape(g) for g, v in features.shapes(m, mask=mask, transform=self.transform)
                     if v == 1]
            geom = shapely.union_all(polys) if len(polys) > 1 else polys[0]
            # pixel outlines are staircases of a vertex per pixel edge: grown by one pixel, then
            # simplified within one pixel, the area still covers every pixel of its cause (the
            # simplified outline stays within a pixel of the grown one) with a few vertices per
            # turn of its edge instead of hundreds (gridding and the route's edges test them all)
            res = max(abs(self.transform.a), abs(self.transform.e))
            geom = geom.buffer(res, quad_segs=2, join_style="mitre").simplify(res, preserve_topology=True)
            to_ll = self._to_ll
            geom = shapely.transform(geom, lambda xy: np.column_stack(to_ll.transform(xy[:, 0], xy[:, 1])))
            out.append(NoGo(geom, cause, label))
        return out


def keel_safe_depth(*, depth: float | None, altitude: float | None, under_keel: float) -> float:
    """The least water depth (m) a vehicle can sail: its depth plus the under-keel margin, or, at an
    altitude above the seabed, that altitude plus the margin (docs/charts.md)."""
    if not math.isfinite(under_keel) or under_keel < 0:
        raise ParameterError(f"--under-keel {under_keel!r} must be >= 0 metres")
    return (altitude if altitude is not None else depth) + under_keel
