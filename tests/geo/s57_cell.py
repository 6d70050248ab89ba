"""Real S-57 cells (an ENC's ``.000``) for the tests, written into a test's folder by GDAL's own
S-57 writer.

pyogrio cannot create an S-57 cell: its write calls CreateLayer, which GDAL's S57 driver does not
support (a new cell has all its layers from the start: the four vector primitive layers and one
per object class of ``s57objectclasses.csv``). The Python ``osgeo`` bindings are not installed, so
this module calls GDAL's C API through ctypes on the libgdal that pyogrio's wheel bundles (the
library pyogrio reads the cell back with): ``GDALCreate`` with the S57 driver, then
``OGR_L_CreateFeature`` into the layers fetched by name.

An S-57 feature has no geometry of its own: its record points (FSPT) at vector primitives. So each
feature is written as its primitives first, then its feature record:

- a point (a rock, a wreck) or a multipoint with depths (soundings, SG3D): one isolated node
  (``IsolatedNode``, RCNM 110);
- an area: its outer ring as one closed edge (``Edge``, RCNM 130: the ring's vertices after
  the first), from and back to one connected node (``ConnectedNode``, RCNM 120) at its first vertex;
- the feature (FRID/FOID): its class code ``OBJL`` (from ``s57objectclasses.csv``), ``PRIM``
  (1 point, 3 area), ``GRUP``, its identifiers, its attributes (ATTF) and the pointers to its
  primitives (``NAME_RCNM``/``NAME_RCID``/``ORNT``/``USAG``/``MASK``).

GDAL's reader then assembles the points and polygons as from any ENC. Coordinates are WGS84
lon/lat, stored as integers at GDAL's default 10^7 per degree (COMF): 1e-7 degree. Only outer
rings (no holes). If libgdal cannot be found (pyogrio installed without a bundled library and none
on the system), the tests that need a cell skip.
"""

from __future__ import annotations

import csv
import ctypes
import ctypes.util
import glob
from functools import cache
from pathlib import Path

import pytest
import shapely

from tests.geo.seabed_files import (
    DEEP,
    LAND,
    OBSTRUCTION,
    ROCK,
    SHALLOW,
    UNSURVEYED,
    WRECK,
)

#: S-57 record names of the vector primitives
RCNM_VI, RCNM_VC, RCNM_VE = 110, 120, 130
#: "null" of ORNT/USAG/MASK (not relevant), the exterior boundary usage, a forward edge, not masked
NULL, EXTERIOR, FORWARD, SHOWN = 255, 1, 1, 2
AGEN = 540  # the producing agency code in the FOID (any number: nothing checks it)


class _Gdal:
    """The few GDAL C functions the writer needs, with their argument and result types."""

    def __init__(self, path: str):
        import pyogrio  # its import sets GDAL_DATA (and PROJ) for its libgdal: the same library

        lib = ctypes.CDLL(path)
        p, i, s, d = ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_double

        def fn(name, res, *args):
            f = getattr(lib, name)
            f.restype, f.argtypes = res, list(args)
            return f

        self.set_config = fn("CPLSetConfigOption", None, s, s)
        self.last_error = fn("CPLGetLastErrorMsg", s)
        self.all_register = fn("GDALAllRegister", None)
        self.driver = fn("GDALGetDriverByName", p, s)
        self.create = fn("GDALCreate", p, p, s, i, i, i, i, ctypes.POINTER(s))
        self.close = fn("GDALClose", i, p)
        self.layer = fn("GDALDatasetGetLayerByName", p, p, s)
        self.defn = fn("OGR_L_GetLayerDefn", p, p)
        self.create_feature = fn("OGR_L_CreateFeature", i, p, p)
        self.new_feature = fn("OGR_F_Create", p, p)
        self.destroy = fn("OGR_F_Destroy", None, p)
        self.field_index = fn("OGR_F_GetFieldIndex", i, p, s)
        self.set_int = fn("OGR_F_SetFieldInteger", None, p, i, i)
        self.set_double = fn("OGR_F_SetFieldDouble", None, p, i, d)
        self.set_string = fn("OGR_F_SetFieldString", None, p, i, s)
        self.set_int_list = fn(
            "OGR_F_SetFieldIntegerList", None, p, i, i, ctypes.POINTER(i)
        )
        self.geometry_from_wkt = fn(
            "OGR_G_CreateFromWkt", i, ctypes.POINTER(s), p, ctypes.POINTER(p)
        )
        self.set_geometry = fn("OGR_F_SetGeometryDirectly", i, p, p)
        data = pyogrio.get_gdal_data_path()
        if data:
            self.set_config(b"GDAL_DATA", str(data).encode())
        self.find_file = fn("CPLFindFile", s, s, s)
        self.all_register()


def libgdal_path() -> str | None:
    """pyogrio's bundled libgdal (Linux pyogrio.libs/, macOS pyogrio/.dylibs/, Windows
    pyogrio.libs/), else a system one."""
    import pyogrio

    pkg = Path(pyogrio.__file__).resolve().parent
    for pattern in ("pyogrio.libs/libgdal*.so*", "pyogrio.libs/gdal*.dll"):
        found = sorted(glob.glob(str(pkg.parent / pattern)))
        if found:
            return found[0]
    found = sorted(glob.glob(str(pkg / ".dylibs" / "libgdal*.dylib")))
    return found[0] if found else ctypes.util.find_library("gdal")


@cache
def _gdal() -> _Gdal:
    path = libgdal_path()
    if path is None:
        pytest.skip(
            "no libgdal found (neither pyogrio's bundled one nor a system one): cannot write an S-57 cell"
        )
    return _Gdal(path)


@cache
def object_class_codes() -> dict[str, int]:
    """S-57 object class acronym -> its code (OBJL), from GDAL's s57objectclasses.csv."""
    found = _gdal().find_file(b"gdal", b"s57objectclasses.csv")
    if not found:
        raise RuntimeError("GDAL finds no s57objectclasses.csv (GDAL_DATA)")
    with open(found.decode(), newline="", encoding="latin-1") as f:
        return {row["Acronym"]: int(row["Code"]) for row in csv.DictReader(f)}


def write_cell(
    path: Path, features, *, comment: str = "gbnn_mission test cell"
) -> Path:
    """An S-57 cell at ``path`` (its name: the data set name) of ``features``: (object class
    acronym, shapely geometry, attributes) each; a Point, a MultiPoint with z (soundings: the
    depths) or a Polygon (its outer ring). Attributes: S-57 acronyms of the class (``DRVAL1``,
    ``OBJNAM``, ``VALSOU``...) -> int, float or str."""
    gdal = _gdal()
    codes = object_class_codes()
    path = Path(path)
    nodes = sum(1 for _, g, _ in features if g.geom_type in ("Point", "MultiPoint"))
    areas = sum(1 for _, g, _ in features if g.geom_type == "Polygon")
    options = [
        f"S57_COMT={comment}",
        f"S57_AGEN={AGEN}",
        f"S57_NOGR={len(features)}",
        f"S57_NOIN={nodes}",
        f"S57_NOCN={areas}",
        f"S57_NOED={areas}",
    ]
    argv = (ctypes.c_char_p * (len(options) + 1))(*[o.encode() for o in options], None)
    drv = gdal.driver(b"S57")
    if not drv:
        raise RuntimeError("GDAL has no S57 driver")
    ds = gdal.create(drv, str(path).encode(), 0, 0, 0, 0, argv)
    if not ds:
        raise RuntimeError(f"GDALCreate(S57, {path}): {gdal.last_error().decode()}")
    err = 0
    try:
        rcid = {RCNM_VI: 0, RCNM_VC: 0, RCNM_VE: 0}

        def primitive(layer: str, rcnm: int, geom, **fields) -> int:
            rcid[rcnm] += 1
            _add(gdal, ds, layer, {"RCNM": rcnm, "RCID": rcid[rcnm], **fields}, geom)
            return rcid[rcnm]

        for n, (cls, geom, attrs) in enumerate(features, start=1):
            if cls not in codes:
                raise ValueError(f"{cls}: not an S-57 object class")
            if geom.geom_type in ("Point", "MultiPoint"):
                node = primitive("IsolatedNode", RCNM_VI, geom)
                prim, refs = 1, ([RCNM_VI], [node], [NULL], [NULL], [NULL])
            elif geom.geom_type == "Polygon":
                if geom.interiors:
                    raise ValueError(f"{cls}: only polygons without holes")
                # S-57 rings are clockwise; the edge holds the vertices between its end nodes
                ring = shapely.geometry.polygon.orient(geom, sign=-1.0).exterior.coords[
                    :-1
                ]
                start = primitive("ConnectedNode", RCNM_VC, shapely.Point(ring[0]))
                ends = {
                    f"{k}_{e}": v
                    for e in (0, 1)
                    for k, v in (
                        ("NAME_RCNM", RCNM_VC),
                        ("NAME_RCID", start),
                        ("ORNT", NULL),
                        ("USAG", NULL),
                        ("TOPI", e + 1),
                        ("MASK", NULL),
                    )
                }
                edge = primitive("Edge", RCNM_VE, shapely.LineString(ring[1:]), **ends)
                prim, refs = 3, ([RCNM_VE], [edge], [FORWARD], [EXTERIOR], [SHOWN])
            else:
                raise ValueError(
                    f"{cls}: a {geom.geom_type}; a cell here takes points, soundings and polygons"
                )
            # GRUP 1: the skin of the earth (depth and land areas), 2: the rest
            group = 1 if cls in ("DEPARE", "LNDARE") else 2
            fields = {
                "RCID": n,
                "PRIM": prim,
                "GRUP": group,
                "OBJL": codes[cls],
                "AGEN": AGEN,
                "FIDN": n,
                "FIDS": 1,
                **dict(zip(("NAME_RCNM", "NAME_RCID", "ORNT", "USAG", "MASK"), refs)),
                **attrs,
            }
            _add(gdal, ds, cls, fields, None)
    finally:
        err = gdal.close(
            ds
        )  # writes the file out (also after an error above, which goes on)
    if err != 0:
        raise RuntimeError(f"GDALClose({path}): {gdal.last_error().decode()}")
    return path


def _add(gdal: _Gdal, ds, layer: str, fields: dict, geom) -> None:
    lyr = gdal.layer(ds, layer.encode())
    if not lyr:
        raise RuntimeError(f"no layer {layer} in the new S-57 cell")
    feat = gdal.new_feature(gdal.defn(lyr))
    try:
        for name, value in fields.items():
            i = gdal.field_index(feat, name.encode())
            if i < 0:
                raise ValueError(f"{layer}: no attribute {name}")
            if isinstance(value, list):
                gdal.set_int_list(
                    feat, i, len(value), (ctypes.c_int * len(value))(*value)
                )
            elif isinstance(value, int):
                gdal.set_int(feat, i, value)
            elif isinstance(value, float):
                gdal.set_double(feat, i, value)
            else:
                gdal.set_string(feat, i, str(value).encode())
        if geom is not None:
            wkt = ctypes.c_char_p(shapely.to_wkt(geom, rounding_precision=-1).encode())
            g = ctypes.c_void_p()
            if gdal.geometry_from_wkt(ctypes.byref(wkt), None, ctypes.byref(g)) != 0:
                raise RuntimeError(
                    f"{layer}: GDAL did not take the geometry {shapely.to_wkt(geom)}"
                )
            gdal.set_geometry(feat, g)
        if gdal.create_feature(lyr, feat) != 0:
            raise RuntimeError(f"{layer}: {gdal.last_error().decode()}")
    finally:
        gdal.destroy(feat)


#: soundings (not a hazard): a multipoint with the depths as z
SOUNDINGS = shapely.MultiPoint([(147.3320, -42.8786, 14.0), (147.3328, -42.8783, 16.5)])


def enc_cell(path: Path) -> Path:
    """The S-57 twin of tests/geo/seabed_files.py's ``enc_geopackage``: land, two rocks, a wreck,
    an obstruction (an area), three depth areas (DRVAL1 1 m, 20 m, none), soundings and a
    coverage (M_COVR; neither a hazard)."""
    return write_cell(
        path,
        [
            (
                "M_COVR",
                shapely.box(147.3300, -42.8800, 147.3340, -42.8778),
                {"CATCOV": 1},
            ),
            ("LNDARE", LAND, {"OBJNAM": "Pier head"}),
            ("UWTROC", ROCK, {"VALSOU": 0.5, "WATLEV": 3}),
            ("UWTROC", shapely.Point(147.3318, -42.8788), {"VALSOU": 1.2, "WATLEV": 3}),
            ("WRECKS", WRECK, {"OBJNAM": "Old ferry", "CATWRK": 2}),
            ("OBSTRN", OBSTRUCTION, {"VALSOU": 2.0}),
            ("DEPARE", SHALLOW, {"DRVAL1": 1.0, "DRVAL2": 5.0}),
            ("DEPARE", DEEP, {"DRVAL1": 20.0, "DRVAL2": 30.0}),
            ("DEPARE", UNSURVEYED, {}),
            ("SOUNDG", SOUNDINGS, {}),
        ],
    )


def soundings_cell(path: Path) -> Path:
    """An S-57 cell with none of the hazard classes: soundings and a coverage."""
    return write_cell(
        path,
        [
            (
                "M_COVR",
                shapely.box(147.3300, -42.8800, 147.3340, -42.8778),
                {"CATCOV": 1},
            ),
            ("SOUNDG", SOUNDINGS, {}),
        ],
    )
