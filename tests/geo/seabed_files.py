"""Small charts and rasters for the tests, written with pyogrio and rasterio into a test's folder:
the harbour survey (gbnn_mission/examples, Hobart, UTM 55S) and what lies under it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely

#: UTM 55S (EPSG:32755) corners of a raster around the harbour survey (526999-527261 E,
#: 5252490-5252670 N), 2 m cells
RASTER_BOUNDS = (526900.0, 5252400.0, 527400.0, 5252800.0)
#: a 40 m x 40 m shoal in it (UTM 55S)
SHOAL = (527100.0, 5252550.0, 527140.0, 5252590.0)


def depth_raster(path: Path, *, deep: float = 20.0, shoal: float = 3.0, cell: float = 2.0,
                 bounds=RASTER_BOUNDS, negative_up: bool = False, crs: str | None = "EPSG:32755",
                 nodata_box=None, shoal_box=SHOAL, driver: str = "GTiff") -> Path:
    """A GeoTIFF of depths ``deep`` m with ``shoal_box`` (UTM; the SHOAL) at ``shoal`` m (as elevations with
    ``negative_up``); ``nodata_box`` (UTM) is left without data. ``driver``: GDAL's raster driver
    (``"BAG"``: a Bathymetry Attributed Grid, elevations as BAG stores them)."""
    import rasterio
    from rasterio.transform import from_origin

    x0, y0, x1, y1 = bounds
    w, h = int(round((x1 - x0) / cell)), int(round((y1 - y0) / cell))
    t = from_origin(x0, y1, cell, cell)
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    xs, ys = x0 + (cols + 0.5) * cell, y1 - (rows + 0.5) * cell
    d = np.full((h, w), deep, np.float32)
    sx0, sy0, sx1, sy1 = shoal_box
    d[(xs >= sx0) & (xs <= sx1) & (ys >= sy0) & (ys <= sy1)] = shoal
    if nodata_box is not None:
        nx0, ny0, nx1, ny1 = nodata_box
        d[(xs >= nx0) & (xs <= nx1) & (ys >= ny0) & (ys <= ny1)] = -9999.0
    if negative_up:
        d = np.where(d == -9999.0, d, -d)
    with rasterio.open(path, "w", driver=driver, width=w, height=h, count=1, dtype="float32", crs=crs,
                       transform=t, nodata=-9999.0) as ds:
        ds.write(d, 1)
    return path


def write_layer(path: Path, layer: str, geoms, fields: dict | None = None, *, crs: str = "EPSG:4326",
                driver: str | None = None, append: bool = False) -> Path:
    """One vector layer of shapely ``geoms`` (and ``fields``: name -> values) with pyogrio."""
    import pyogrio.raw as raw

    fields = fields or {"name": [f"{layer} {i}" for i in range(len(geoms))]}
    names = list(fields)
    data = [np.asarray(v, dtype=object if isinstance(v[0], str) else float) for v in fields.values()]
    types = {g.geom_type for g in geoms}
    raw.write(path, np.array([shapely.to_wkb(g) for g in geoms], dtype=object), data, names, layer=layer,
              driver=driver, geometry_type=types.pop() if len(types) == 1 else "Unknown", crs=crs,
              append=append)
    return path


#: lon/lat of hazards inside the harbour survey (147.3306-147.3338 E, 42.8781-42.8797 S)
ROCK = shapely.Point(147.3315, -42.8790)
WRECK = shapely.Point(147.3330, -42.8785)
LAND = shapely.box(147.3306, -42.8797, 147.3312, -42.8792)
OBSTRUCTION = shapely.box(147.3322, -42.8794, 147.3324, -42.8792)
SHALLOW = shapely.box(147.3326, -42.8796, 147.3332, -42.8792)   # DRVAL1 1 m
DEEP = shapely.box(147.3306, -42.8790, 147.3338, -42.8781)       # DRVAL1 20 m
UNSURVEYED = shapely.box(147.3334, -42.8796, 147.3337, -42.8793)  # no DRVAL1 (written as NULL)


def enc_geopackage(path: Path) -> Path:
    """A GeoPackage with an ENC's layers (S-57 object classes and attribute names): two rocks and
    one of each other hazard class, three depth areas (DRVAL1 1 m, 20 m, none) and soundings (not
    a hazard)."""
    write_layer(path, "LNDARE", [LAND], {"OBJNAM": ["Pier head"]}, driver="GPKG")
    write_layer(path, "UWTROC", [ROCK, shapely.Point(147.3318, -42.8788)], {"VALSOU": [0.5, 1.2]},
                driver="GPKG", append=True)
    write_layer(path, "WRECKS", [WRECK], {"OBJNAM": ["Old ferry"]}, driver="GPKG", append=True)
    write_layer(path, "OBSTRN", [OBSTRUCTION], {"VALSOU": [2.0]}, driver="GPKG", append=True)
    write_layer(path, "DEPARE", [SHALLOW, DEEP, UNSURVEYED], {"DRVAL1": [1.0, 20.0, float("nan")],
                                                              "DRVAL2": [5.0, 30.0, float("nan")]},
                driver="GPKG", append=True)
    write_layer(path, "SOUNDG", [shapely.Point(147.3320, -42.8786)], {"DEPTH": [14.0]}, driver="GPKG",
                append=True)
    return path
