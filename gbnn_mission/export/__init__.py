"""Exports (``.waypoints``, ``.plan``, ``.geojson``, ``.kml``) and the mission readers.

:func:`write_outputs` renders every requested file in memory first and then writes them all
atomically, so bad input or an unknown extension never leaves partial output files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from gbnn_mission.errors import ExportError, InputError
from gbnn_mission.export.files import write_all
from gbnn_mission.export.geofile import render_geojson, render_kml
from gbnn_mission.export.layers import MapLayers
from gbnn_mission.export.qgc_plan import PlanFence, read_plan, render_plan
from gbnn_mission.export.waypoints import read_waypoints, render_waypoints
from gbnn_mission.mission.items import Mission

MISSION_EXTENSIONS = (".waypoints", ".plan")
MAP_EXTENSIONS = (".geojson", ".kml")


def read_mission(path: str | Path) -> Mission:
    """Read a ``.waypoints`` or ``.plan`` file, by extension. Raises :class:`InputError` for any
    other extension, :class:`MissionError` for bad content."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".waypoints":
        return read_waypoints(path)
    if ext == ".plan":
        return read_plan(path)
    raise InputError(f"{path}: unknown mission file extension {path.suffix!r}; use .waypoints "
                     "(QGC WPL 110) or .plan (QGroundControl)")


def check_extensions(paths: Iterable[str | Path]) -> None:
    """Raise :class:`ExportError` for an output whose extension no writer knows."""
    for p in paths:
        ext = Path(p).suffix.lower()
        if ext not in MISSION_EXTENSIONS + MAP_EXTENSIONS:
            raise ExportError(f"--out {p}: unknown extension {Path(p).suffix or '(none)'!r}; use "
                              + ", ".join(MISSION_EXTENSIONS + MAP_EXTENSIONS))


def part_path(path: Path, part: int, parts: int) -> Path:
    """``survey.waypoints`` -> ``survey.part2.waypoints`` when there is more than one part."""
    return path if parts == 1 else path.with_name(f"{path.stem}.part{part}{path.suffix}")


def render_outputs(paths: Iterable[str | Path], layers: MapLayers, fence: PlanFence = PlanFence(),
                   *, cruise_speed: float = 1.0) -> dict[Path, str]:
    """Every output file's text, by path (mission files one per part)."""
    paths = [Path(p) for p in paths]
    check_extensions(paths)
    out: dict[Path, str] = {}
    n = len(layers.missions)
    for p in paths:
        ext = p.suffix.lower()
        if ext == ".geojson":
            out[p] = render_geojson(layers)
        elif ext == ".kml":
            out[p] = render_kml(layers)
        for k, m in enumerate(layers.missions, start=1):
            if ext == ".waypoints":
                out[part_path(p, k, n)] = render_waypoints(m)
            elif ext == ".plan":
                out[part_path(p, k, n)] = render_plan(m, fence, cruise_speed=cruise_speed)
    return out


def write_outputs(paths: Iterable[str | Path], layers: MapLayers, fence: PlanFence = PlanFence(),
                  *, cruise_speed: float = 1.0, extra: dict[Path, str | bytes] | None = None) -> list[Path]:
    """Render and atomically write every output (plus ``extra`` files). Returns the paths."""
    contents: dict[Path, str | bytes] = dict(render_outputs(paths, layers, fence, cruise_speed=cruise_speed))
    contents.update(extra or {})
    return write_all(contents)


__all__ = ["read_mission", "read_plan", "read_waypoints", "write_outputs", "render_outputs",
           "check_extensions", "part_path", "MapLayers", "PlanFence"]
