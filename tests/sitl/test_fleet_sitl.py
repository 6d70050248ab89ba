"""serve with a fleet of two real ArduSub SITLs side by side (``-I 0`` and ``-I 1``, each in its
own network namespace, speed-up 10), docked 20 m apart: a small survey shared, each cell swept by
its owner only, 100% covered. Bounded: 60 cells of 4 m, about 20 s of wall time."""

from __future__ import annotations

import numpy as np
import pytest

from gbnn_mission.service.config import ServiceConfig
from gbnn_mission.transport import connect
from sitl.ardusub_sitl import ArduSubSITL
from tests.sitl.conftest import HEARTBEAT_HZ, LINK, SPEEDUP, box_geojson, ll, reset_vehicle, sitl_reason, sitl_tier

pytestmark = sitl_tier


@pytest.fixture(scope="module")
def two_sitls(compiled_kernels):
    """Two booted SITLs: instance 0 at HOME, instance 1 20 m east of it."""
    reason = sitl_reason()
    if reason:
        pytest.skip(reason)
    lat, lon = ll(0.0, 20.0)
    sitls = [ArduSubSITL.from_env(speedup=SPEEDUP, instance=0),
             ArduSubSITL.from_env(speedup=SPEEDUP, instance=1, home=f"{lat:.7f},{lon:.7f},0,0")]
    try:
        for s in sitls:
            s.start()
        for s in sitls:
            with connect(s.url, "pymavlink", **LINK["pymavlink"]) as link:
                s.wait_ready(link, timeout=90)
        yield sitls
    finally:
        for s in sitls:
            s.stop()


def test_two_sitls_share_a_survey_each_cell_swept_by_its_owner(tmp_path, two_sitls):
    from gbnn_mission.service.runner import Service

    for s in two_sitls:
        reset_vehicle(s)
    survey = box_geojson(tmp_path / "box.geojson", 4.0, -8.0, 28.0, 32.0)  # 40 m x 24 m north of the docks
    cfg = ServiceConfig.from_dict({
        "survey": {"file": str(survey), "cell_size_m": 4.0, "lane_angle": 0.0},
        "mission": {"depth_m": 2.0, "end": "surface"},
        "vehicle": [{"name": f"sub{k}", "connect": s.url, "timeout_s": 30.0, "heartbeat_hz": HEARTBEAT_HZ}
                    for k, s in enumerate(two_sitls)],
        "fleet": {"silent_s": 3.0},
        "service": {"state_dir": str(tmp_path / "state"), "port": 0, "retry_delay_s": 0.5, "sonar": False},
    })
    service = Service(cfg, transport_options={k: v for k, v in LINK["pymavlink"].items()
                                                   if k != "heartbeat_hz"})
    try:
        service.start()
        owner = service.owner.copy()
        shares = service.shares()
        assert shares["sub0"] > 10 and shares["sub1"] > 10, shares
        assert service.divisions[0]["unswept"] == 0 and service.divisions[0]["swept_twice"] == 0
        done = service.wait_done(10 + 3 * 400 / SPEEDUP)
        st = service.status()
        assert done, st
        for s in two_sitls:
            assert s.running(), s.log_text()[-1000:]
    finally:
        service.stop()
    assert st["coverage_rate"] == 1.0, st
    assert len(service.owner_history) == 1, "one division: nobody dropped out"
    reach = service.reachable() & (owner >= 0)
    by_owner = np.zeros_like(reach)
    for v in service.vehicles:
        mine = v.tracker.covered & (owner == v.index)
        assert mine.sum() > 10, f"{v.name} swept {int(mine.sum())} cells of its share"
        by_owner |= mine
    missed = reach & ~by_owner
    assert not missed.any(), f"{int(missed.sum())} cells not swept by the vehicle they were given to"
    assert all(v.dropped is None for v in service.vehicles)


def test_one_sitl_killed_mid_survey_the_other_finishes_its_cells(tmp_path, two_sitls):
    """Runs last in this module: it stops the second SITL."""
    from gbnn_mission.service.runner import Service
    from tests.sitl.conftest import wait_for

    for s in two_sitls:
        reset_vehicle(s)
    survey = box_geojson(tmp_path / "box.geojson", 4.0, -8.0, 28.0, 32.0)
    cfg = ServiceConfig.from_dict({
        "survey": {"file": str(survey), "cell_size_m": 4.0, "lane_angle": 0.0},
        "mission": {"depth_m": 2.0, "end": "surface"},
        "vehicle": [{"name": f"sub{k}", "connect": s.url, "timeout_s": 30.0, "heartbeat_hz": HEARTBEAT_HZ}
                    for k, s in enumerate(two_sitls)],
        "fleet": {"silent_s": 2.0, "reconnect_s": 5.0},
        "service": {"state_dir": str(tmp_path / "state"), "port": 0, "retry_delay_s": 0.5, "sonar": False},
    })
    service = Service(cfg, transport_options={k: v for k, v in LINK["pymavlink"].items()
                                                   if k != "heartbeat_hz"})
    try:
        service.start()
        wait_for(lambda: service.status()["coverage_rate"] > 0.3, 10 + 3 * 200 / SPEEDUP, "30% covered")
        two_sitls[1].stop()  # killed: its link goes silent
        out = wait_for(lambda: [e for e in service.store.events(1000) if e["kind"] == "dropout"], 20, "the dropout")
        assert out[0]["vehicle"] == "sub1" and "link silent" in out[0]["cause"], out
        div = wait_for(lambda: [d for d in service.divisions if "dropped out" in d["reason"]
                                and "all_verified_s" in d], 30, "the re-division")[0]
        assert div["vehicles"] == ["sub0"] and div["cells"] > 0 and div["unswept"] == 0
        done = service.wait_done(10 + 3 * 400 / SPEEDUP)
        st = service.status()
        assert done, st
    finally:
        service.stop()
    assert st["coverage_rate"] == 1.0, st
    after = service.owner_history[1][1]
    assert not (after == 1).any(), "the killed vehicle keeps no share"
    sub0 = service.vehicles[0]
    theirs = after == 0
    assert theirs.sum() == div["cells"]
    missed = theirs & ~sub0.tracker.covered
    assert not missed.any(), f"{int(missed.sum())} cells given to sub0 after the dropout it did not sweep"
