"""mission/mavcodes.py: the MAVLink numbers a plan writes are pymavlink's, under its names."""

from __future__ import annotations

import subprocess
import sys

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.mission import mavcodes


def _constants():
    return {k: v for k, v in vars(mavcodes).items() if k.isupper() and isinstance(v, int)}


def test_every_number_is_the_dialect_s():
    consts = _constants()
    assert len(consts) >= 16
    for name, value in consts.items():
        assert getattr(mavlink, name) == value, name


def test_every_name_is_the_dialect_s():
    assert set(mavcodes.NAMES) == {"MAV_CMD", "MAV_FRAME"}
    for enum, names in mavcodes.NAMES.items():
        assert names, enum
        for value, name in names.items():
            assert mavlink.enums[enum][value].name == name
            assert mavcodes.enum_name(enum, value) == name


def test_a_number_not_listed_is_looked_up_in_the_dialect():
    assert 22 not in mavcodes.NAMES["MAV_CMD"]
    assert mavcodes.enum_name("MAV_CMD", 22) == mavlink.enums["MAV_CMD"][22].name == "MAV_CMD_NAV_TAKEOFF"
    assert mavcodes.enum_name("MAV_CMD", 65_000) is None
    assert mavcodes.enum_name("NO_SUCH_ENUM", 1) is None


def test_building_and_rendering_a_mission_does_not_import_the_dialect():
    code = ("import sys\nfrom gbnn_mission.mission.build import build_mission, MissionOptions\n"
            "from gbnn_mission.export import render_outputs\n"
            "assert not any(m.startswith('pymavlink') for m in sys.modules), sorted(sys.modules)\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
