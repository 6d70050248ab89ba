"""Mission items: the MAVLink MISSION_ITEM_INT fields, as values that cross stage boundaries.

A :class:`Mission` holds the items in upload order, item 0 being home (ArduPilot ignores the
uploaded home and keeps its own; we write the launch point there). Frames and commands are
named as pymavlink's generated dialect names them (``mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT``:
mission/mavcodes.py, checked against the dialect), never bare numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from operator import attrgetter

import numpy as np

from gbnn_mission.errors import MissionError
from gbnn_mission.mission import mavcodes

MISSION_TYPE = mavcodes.MAV_MISSION_TYPE_MISSION
_seq, _current = attrgetter("seq"), attrgetter("current")


def deg_to_e7(deg: float) -> int:
    """Degrees to MAVLink's int32 1e-7 degrees (rounded to nearest)."""
    return int(round(deg * 1e7))


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT. ``x``/``y`` are latitude/longitude in 1e-7 degrees for global frames
    (the MAVLink int encoding), ``z`` is metres (negative = below the surface in the relative frame).
    """

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1
    mission_type: int = MISSION_TYPE

    @property
    def lat(self) -> float:
        return self.x / 1e7

    @property
    def lon(self) -> float:
        return self.y / 1e7

    @property
    def is_nav(self) -> bool:
        """True for navigation commands that have a position (waypoint, land, loiter, RTL...)."""
        return self.command < mavcodes.MAV_CMD_NAV_LAST

    @property
    def has_position(self) -> bool:
        return bool(self.is_nav and self.command != mavcodes.MAV_CMD_NAV_RETURN_TO_LAUNCH and (self.x or self.y))

    def with_seq(self, seq: int) -> "MissionItem":
        return replace(self, seq=seq)

    @classmethod
    def waypoint(cls, seq: int, lat: float, lon: float, z: float, *,
                 frame: int = mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                 acceptance_radius: float = 0.0, hold_s: float = 0.0) -> "MissionItem":
        """A MAV_CMD_NAV_WAYPOINT; param4 (yaw) 0: ArduSub reads back NaN yaw as 0 anyway.
        ``acceptance_radius`` (param2) is not stored by ArduSub, which uses WPNAV_RADIUS."""
        for name, v in (("latitude", lat), ("longitude", lon), ("z", z)):
            if not math.isfinite(v):
                raise MissionError(f"waypoint {seq}: {name} {v!r} is not a finite number")
        return cls(seq=seq, frame=frame, command=mavcodes.MAV_CMD_NAV_WAYPOINT,
                   param1=hold_s, param2=acceptance_radius, x=deg_to_e7(lat), y=deg_to_e7(lon), z=z)

    @classmethod
    def waypoints(cls, first_seq: int, latlons, z: float, *,
                  frame: int = mavcodes.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                  acceptance_radius: float = 0.0, hold_s: float = 0.0) -> list["MissionItem"]:
        """:meth:`waypoint` of each (lat, lon) of ``latlons`` (Python or numpy float64s),
        numbered from ``first_seq``: the same items (and the same error for the first number that
        is not finite), made in bulk for a mission of thousands."""
        ll = np.asarray(latlons, dtype=float).reshape(-1, 2)
        if not (math.isfinite(z) and np.isfinite(ll).all()):
            for i, (lat, lon) in enumerate(ll.tolist()):  # raises for the first one, as waypoint() does
                cls.waypoint(first_seq + i, lat, lon, z, frame=frame,
                             acceptance_radius=acceptance_radius, hold_s=hold_s)
        # deg_to_e7 of each: the same product, and rint rounds half to even as round() does
        x, y = np.rint(ll * 1e7).astype(np.int64).T.tolist()
        fields = dict(cls(0, frame, mavcodes.MAV_CMD_NAV_WAYPOINT, hold_s, acceptance_radius, z=z).__dict__)
        out = []
        for seq, e7x, e7y in zip(range(first_seq, first_seq + len(x)), x, y):
            one = fields.copy()
            one["seq"], one["x"], one["y"] = seq, e7x, e7y
            out.append(cls._of_fields(one))
        return out

    @classmethod
    def _of_fields(cls, fields: dict) -> "MissionItem":
        """The item whose fields are ``fields`` (every field, in their order): what ``cls(**fields)``
        makes, without its frozen ``__init__``'s one ``object.__setattr__`` per field."""
        item = object.__new__(cls)
        object.__setattr__(item, "__dict__", fields)
        return item


@dataclass(frozen=True)
class Mission:
    """Items in upload order, item 0 home; seq numbers are 0..N-1.

    Raises :class:`MissionError` if the seq numbers are not contiguous from 0.
    """

    items: tuple[MissionItem, ...]
    name: str = "mission"
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        items = tuple(self.items)
        object.__setattr__(self, "items", items)
        if list(map(_seq, items)) != list(range(len(items))):
            i, it = next((i, it) for i, it in enumerate(items) if it.seq != i)
            raise MissionError(f"{self.name}: item {i} has seq {it.seq}; seq must run 0..{len(items) - 1}")

    def __len__(self) -> int:
        return len(self.items)

    def column(self, name: str) -> np.ndarray:
        """The field ``name`` of every item (home first) as a read-only float array: read at C
        speed (``attrgetter``) the first time, then kept (the report, the track and the map
        read the same fields of thousands of items)."""
        col = self._columns.get(name)
        if col is None:
            col = np.fromiter(map(attrgetter(name), self.items), dtype=float, count=len(self.items))
            col.setflags(write=False)
            self._columns[name] = col
        return col

    @cached_property
    def _columns(self) -> dict[str, np.ndarray]:
        return {}

    @property
    def home(self) -> MissionItem | None:
        return self.items[0] if self.items else None

    @classmethod
    def from_items(cls, items, *, name: str = "mission", meta: dict | None = None) -> "Mission":
        """Renumber ``items`` 0..N-1 (and set ``current`` on item 0 only: MAVSDK's rule)."""
        # items already numbered (the mission builder makes them so) are kept as they are
        items = tuple(items)
        if list(map(_seq, items)) == list(range(len(items))) and \
                list(map(_current, items)) == [1] + [0] * (len(items) - 1):
            out = items
        else:
            out = tuple(it if it.seq == i and it.current == (i == 0) else
                        replace(it, seq=i, current=1 if i == 0 else 0) for i, it in enumerate(items))
        return cls(out, name=name, meta=dict(meta or {}))
