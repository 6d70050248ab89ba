"""On the real ArduSub SITL (its flat seafloor about 51 m below home, an analog rangefinder
looking down, RNGFND1_MAX 30 m): an altitude survey planned with ``plan --altitude 10
--descent-depth 41`` and started with ``upload --start`` from the surface is flown to done, the
rangefinder within 1.5 m of 10 m along the lanes; the same survey without the descent is a failed
start with the vehicle's terrain-failsafe reason, never "started" (marked ``sitl``)."""

from __future__ import annotations

import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.cli import main
from gbnn_mission.export import read_mission
from gbnn_mission.export.waypoints import render_waypoints
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import plan_survey
from tests.sitl.conftest import box_geojson, sim_wait, sitl_tier, wait_for

pytestmark = [*sitl_tier, pytest.mark.timeout(600)]

ALTITUDE = 10.0
#: the seafloor is about 50.9 m down (the rangefinder reads 10.0 m at 40.9 m): 41 m is within reach
DESCENT = 41.0
TERRAIN = (mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)


class Ranges:
    """DISTANCE_SENSOR readings (m) with the mission item current at the time, armed or not."""

    def __init__(self):
        self.seq, self.armed, self.readings = 0, False, []
        self._lock = threading.Lock()

    def __call__(self, name, f):
        with self._lock:
            if name == "MISSION_CURRENT":
                self.seq = f["seq"]
            elif name == "HEARTBEAT":
                self.armed = bool(f["base_mode"] & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            elif name == "DISTANCE_SENSOR" and f["orientation"] == mavlink.MAV_SENSOR_ROTATION_PITCH_270:
                self.readings.append((self.seq, f["current_distance"] / 100, self.armed))

    def during(self, seqs) -> list[float]:
        with self._lock:
            return [d for s, d, armed in self.readings if s in seqs and armed]


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    """A 24 m x 16 m box 10 m north-east of home: 8 m lanes north."""
    return box_geojson(tmp_path_factory.mktemp("seabed") / "seabed-box.geojson", 10, 10, 34, 26)


def test_terrain_mission_without_a_descent_is_a_failed_start(box, vehicle, open_link, tmp_path, capsys):
    """The issue's scenario: terrain-frame waypoints from the surface (50 m over the seabed, beyond
    the rangefinder's 30 m). ArduSub takes AUTO, then "Terrain data (rangefinder) not available",
    the failsafe and a disarm: ``upload --start`` says so with exit code 2, never "started"."""
    watch, rec = open_link("pymavlink", url=vehicle.urls[1])  # a second GCS: keeps the heartbeat going
    plan = plan_survey(Survey.from_file(box), cell_size=8, lane_angle=0.0,
                       options=MissionOptions(altitude=ALTITUDE))  # the library: no descent asked for
    f = tmp_path / "no-descent.waypoints"
    f.write_text(render_waypoints(plan.missions[0]))
    assert read_mission(f).items[1].frame in TERRAIN
    rc = main(["upload", str(f), "--connect", vehicle.url, "--transport", "pymavlink", "--start",
               "--heartbeat-hz", "10", "--timeout", "30", "--start-timeout", "60"])
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    assert "started" not in out and err.count("\n") == 1, (out, err)
    print(err.strip())
    assert "the vehicle disarmed" in err and "Terrain" in err, err
    assert "rangefinder RNGFND1_TYPE 1, looking down, 0.2-30 m (RNGFND1_MAX)" in out, out
    wait_for(lambda: watch.status().armed is False, 10, "disarmed")


@pytest.mark.parametrize("transport", ["mavsdk"])
def test_altitude_survey_flown_from_the_surface_to_done(box, vehicle, open_link, tmp_path, capsys, transport):
    """plan --altitude 10 --descent-depth 41, upload --start --follow: the descent in the depth
    frame, then the lanes in the terrain frame, to the end (surfaced); every rangefinder reading
    while the vehicle sails the lanes is within 1.5 m of 10 m."""
    watch, rec = open_link("pymavlink", url=vehicle.urls[1])
    ranges = Ranges()
    watch.add_listener(ranges)
    out_file = tmp_path / "alt.waypoints"
    assert main(["plan", str(box), "--cell-size", "8", "--lane-angle", "0", "--altitude", f"{ALTITUDE:g}",
                 "--descent-depth", f"{DESCENT:g}", "--quiet", "--out", str(out_file)]) == 0
    sent = read_mission(out_file)
    terrain = [it.seq for it in sent.items if it.frame in TERRAIN and it.command == mavlink.MAV_CMD_NAV_WAYPOINT]
    assert sent.items[1].z == -DESCENT and terrain[0] == 2 and len(terrain) >= 4
    capsys.readouterr()
    t0 = rec.now
    rc = main(["upload", str(out_file), "--connect", vehicle.url, "--transport", transport, "--start", "--follow",
               "--heartbeat-hz", "10", "--timeout", "30"])
    out, err = capsys.readouterr()
    assert rc == 0, (out, err)
    assert "started: armed, mode AUTO" in out and "mission complete" in out, out
    for seq in terrain:
        assert rec.reached_at(seq, t0) is not None, f"no REACHED {seq}"
    # along the lanes: sailing from the first terrain waypoint to the last (seq 3 .. last)
    lanes = ranges.during(range(terrain[1], terrain[-1] + 1))
    assert len(lanes) > 50, len(lanes)
    worst = max(abs(d - ALTITUDE) for d in lanes)
    print(f"rangefinder along the lanes: {min(lanes):.2f}-{max(lanes):.2f} m ({len(lanes)} readings)")
    assert worst <= 1.5, (min(lanes), max(lanes))
    wait_for(lambda: (watch.status().z or -99) > -1.0, sim_wait(10), "back at the surface")
