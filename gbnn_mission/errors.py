"""The package's one exception tree.

Every error raised on purpose by gbnn_mission derives from :class:`GBNNMissionError`, so a caller
(and the CLI) can catch one type. The tree is shallow: one class per stage that can fail.
Messages say what was wrong, name the input (file, feature, cell, coordinate) and how to fix it.
"""

from __future__ import annotations


class GBNNMissionError(Exception):
    """Base class of every error gbnn_mission raises on purpose."""


class InputError(GBNNMissionError):
    """A user-supplied file or value cannot be used (unreadable, malformed, out of range)."""


class ParameterError(InputError):
    """A planner, grid or mission parameter is out of its valid range."""


class MapError(InputError):
    """A grid map is unreadable or inconsistent (no start, start on an obstacle, ragged rows)."""


class GeometryError(InputError):
    """A survey or obstacle geometry is invalid (self-intersection, not lon/lat, empty)."""


class PlanningError(GBNNMissionError):
    """The planner cannot continue (e.g. the vehicle's cell became an obstacle)."""


class MissionError(GBNNMissionError):
    """Mission items cannot be built, split or parsed."""


class ExportError(GBNNMissionError):
    """A mission or track cannot be written in the requested format."""


class TransportError(GBNNMissionError):
    """Talking to the vehicle failed.

    Attributes:
        call: the operation that failed (e.g. ``"upload_mission"``).
        result: the MAVLink / MAVSDK result name (e.g. ``"MAV_MISSION_NO_SPACE"``, ``"TIMEOUT"``).
        on_vehicle: what is known to be stored on the vehicle after the failure, if it was read.
    """

    def __init__(self, message: str, *, call: str = "", result: str = "", on_vehicle=None):
        super().__init__(message)
        self.call = call
        self.result = result
        self.on_vehicle = on_vehicle


class ServiceError(GBNNMissionError):
    """The replanning service cannot do what was asked (bad config, bad request, bad state)."""
