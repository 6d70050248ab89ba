"""What the map exports and pictures draw, in WGS84 lon/lat: survey, grown obstacles, track and
waypoints. Built by the pipeline from the survey grid and the missions."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from shapely.geometry.base import BaseGeometry

from gbnn_mission.geo.gridding import (
    Keepout,  # here in lon/lat: grown obstacles as drawn
)
from gbnn_mission.mission.items import Mission


@dataclass(frozen=True)
class MapLayers:
    """Layers of a planned survey. ``track`` is (lon, lat) pairs: launch point, then every
    waypoint of every part in order; ``missions`` are the parts. ``swath`` (the water the track
    sweeps), ``unswept`` (the navigable water it leaves) and ``swept_share`` (docs/swath.md),
    when the pipeline measured them."""

    name: str
    survey: BaseGeometry
    keepouts: tuple[Keepout, ...]
    track: tuple[tuple[float, float], ...]
    missions: tuple[Mission, ...]
    epsg: int | None = None
    swath: BaseGeometry | None = None
    unswept: BaseGeometry | None = None
    swept_share: float | None = None

    def waypoint_rows(self) -> tuple[tuple, ...]:
        """(part, seq, command, lat, lon, z) of every item that has a position (home excluded);
        made once (the exporters and pictures each read them)."""
        return self._waypoint_rows

    @cached_property
    def _waypoint_rows(self) -> tuple[tuple, ...]:
        return tuple((part, it.seq, it.command, it.lat, it.lon, it.z)
                     for part, m in enumerate(self.missions, start=1)
                     for it in m.items[1:] if it.has_position)
