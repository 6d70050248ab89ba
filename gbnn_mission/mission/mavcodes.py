"""The MAVLink numbers a plan writes, under the names pymavlink's generated ``ardupilotmega``
dialect gives them, without importing the dialect.

The dialect is a megabyte of generated Python: importing it took ~60 ms of a ``plan`` process
(docs/cli.md, Start-up), which writes a dozen of its numbers and reads none of its messages.
They are here under the dialect's own names, so code reads ``mavcodes.MAV_CMD_NAV_WAYPOINT`` where
it read ``mavlink.MAV_CMD_NAV_WAYPOINT``, never a bare 16; tests/mission/test_mavcodes.py checks
every number and every name against the dialect. The code that talks to a vehicle (transport/,
the service) imports the dialect itself, and :func:`enum_name` asks it for a number not listed.
"""

from __future__ import annotations

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_LAST = 95
MAV_CMD_DO_CHANGE_SPEED = 178

MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
MAV_FRAME_GLOBAL_TERRAIN_ALT_INT = 11

SPEED_TYPE_GROUNDSPEED = 1
MAV_MISSION_TYPE_MISSION = 0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_SUBMARINE = 12

#: enum -> {value: the dialect's name}, for the commands and frames above
NAMES: dict[str, dict[int, str]] = {
    enum: {v: k for k, v in globals().items() if k.startswith(enum + "_") and isinstance(v, int)}
    for enum in ("MAV_CMD", "MAV_FRAME")
}


def enum_name(enum: str, value: int) -> str | None:
    """The dialect's name of ``value`` in ``enum`` (``"MAV_CMD"``, ``"MAV_FRAME"``, ...), None if
    the dialect has none; a value not listed here is looked up in the dialect.

    >>> enum_name("MAV_CMD", 16)
    'MAV_CMD_NAV_WAYPOINT'
    """
    name = NAMES.get(enum, {}).get(value)
    if name is None:
        from pymavlink.dialects.v20 import ardupilotmega as mavlink
        entry = mavlink.enums.get(enum, {}).get(value)
        name = None if entry is None else entry.name
    return name
