"""divide(): every reachable cell swept by exactly one vehicle, balanced by duration, the tracks
apart at the same estimated time; the same for the rest of a survey (a re-division)."""

import numpy as np
import pytest

from gbnn_mission.errors import ParameterError
from gbnn_mission.fleet import divide, redivide
from gbnn_mission.fleet.separation import TimedTrack
from gbnn_mission.geo.gridding import grid_survey
from gbnn_mission.geo.launch import entry_cell
from gbnn_mission.geo.survey import Survey
from gbnn_mission.grid.moves import reachable_mask
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import sailed_cells, track_metres
from tests.checkers import check_legs_clear, check_mission_seq, check_track_covers
from tests.conftest import EXAMPLES

#: a dock on the harbour's west shore, 25 m outside the survey
DOCK = (-42.87949, 147.33032)
OPTIONS = MissionOptions(depth=3)


@pytest.fixture(scope="module")
def grid():
    survey = Survey.from_file(EXAMPLES / "harbour.survey.geojson",
                              obstacles=[EXAMPLES / "harbour.obstacles.geojson"], clearance=1)
    return grid_survey(survey, cell_size=6)


def check_fleet(fp, todo, *, separation_m):
    """The fleet invariants, checked from the plans themselves."""
    swept = [v.swept for v in fp.vehicles]
    count = np.sum(swept, axis=0)
    assert np.array_equal(count > 0, todo), "the vehicles do not sweep exactly the cells to sweep"
    assert count.max() == 1, f"{int((count > 1).sum())} cells swept by two vehicles"
    assert fp.swept_twice == 0 and fp.unswept == 0
    for v in fp.vehicles:
        assert np.array_equal(v.swept, v.part), f"vehicle {v.index + 1} does not sweep its part"
        check_track_covers(v.plan.route.cells, v.swept)
        for m in v.plan.missions:
            check_mission_seq(m)
    # independent of the module's exact check: every pair sampled every 0.25 s
    for i, a in enumerate(fp.vehicles):
        for b in fp.vehicles[i + 1:]:
            lo = max(0.0 if a.track.waits else a.delay_s, 0.0 if b.track.waits else b.delay_s)
            hi = min(a.finish_s, b.finish_s)  # surface at the end: out of the way after it
            t = np.arange(lo, hi, 0.25)
            if len(t):
                d = np.hypot(*(a.track.at(t, a.delay_s) - b.track.at(t, b.delay_s)).T)
                assert d.min() >= separation_m - 1e-6, (a.index, b.index, float(d.min()))
    assert fp.closest is None or fp.closest.distance_m >= separation_m


@pytest.mark.parametrize("method", ["strips", "tour", "darp"])
@pytest.mark.parametrize("n", [2, 3])
def test_a_fleet_from_one_dock_covers_everything_once(grid, method, n):
    start = entry_cell(grid, *DOCK)
    fp = divide(grid, [start] * n, launch_latlons=[DOCK] * n, options=OPTIONS, method=method)
    todo = reachable_mask(grid.navigable, start)
    check_fleet(fp, todo, separation_m=2 * grid.cell_size)
    durations = [v.duration_s for v in fp.vehicles]
    assert max(durations) <= 1.15 * min(durations), durations
    for v in fp.vehicles:
        check_legs_clear(v.plan.missions, grid.survey.area,
                         [grid.geometry_to_lonlat(k.geometry) for k in grid.keepouts], grid.epsg,
                         launch=DOCK, docks=True)
    # the first vehicle launches at once, the others after it, each delay no longer than needed
    assert fp.vehicles[0].delay_s == 0 and all(v.delay_s > 0 for v in fp.vehicles[1:])
    # the timed track is the exported mission's
    v = fp.vehicles[-1]
    assert np.allclose(v.track.points, track_metres(grid, v.plan.missions, DOCK))


def test_redivision_shares_the_rest_among_the_vehicles_where_they_are(grid):
    """What the fleet service calls when a vehicle drops out: the covered mask and the positions
    of the vehicles left in, the rest divided among them, from where they are, at depth."""
    nav = grid.navigable
    covered = np.zeros_like(nav)
    covered[:, : grid.width // 2] = nav[:, : grid.width // 2]
    ys, xs = np.nonzero(nav & ~covered)
    here = [(int(xs[0]), int(ys[0])), (int(xs[-1]), int(ys[-1]))]
    lonlat = grid.cell_to_lonlat(here)
    latlons = [(float(la), float(lo)) for lo, la in lonlat]
    fp = redivide(grid, latlons, options=OPTIONS, covered=covered)
    todo = reachable_mask(nav, here[0]) & ~covered
    check_fleet(fp, todo, separation_m=2 * grid.cell_size)
    for v in fp.vehicles:
        assert not (v.swept & covered).any(), "a re-division sweeps covered water again"
        assert tuple(sailed_cells(v.plan.result.path)[0]) == v.start
    assert [v.delay_s for v in fp.vehicles] == [0.0, 0.0]   # far apart already: both go at once
    assert all(v.track.waits for v in fp.vehicles)          # in the water, not on a dock
    # at depth: no descent in the first leg
    v = fp.vehicles[0]
    assert v.duration_s == pytest.approx(TimedTrack.from_points(v.track.points).duration_s)


def test_one_vehicle_is_the_single_plan(grid):
    start = entry_cell(grid, *DOCK)
    fp = divide(grid, [start], launch_latlons=[DOCK], options=OPTIONS)
    assert len(fp.vehicles) == 1 and fp.closest is None and fp.unswept == 0


@pytest.mark.parametrize("kw, match", [
    ({"method": "voronoi"}, "fleet method 'voronoi'"),
    ({"separation_m": -1.0}, "--separation -1"),
    ({"launch_latlons": [DOCK]}, "1 launch points for 2 vehicles"),
])
def test_bad_fleet_parameters_are_refused(grid, kw, match):
    start = entry_cell(grid, *DOCK)
    args = {"launch_latlons": [DOCK, DOCK], **kw}
    with pytest.raises(ParameterError, match=match):
        divide(grid, [start, start], options=OPTIONS, **args)


def test_more_vehicles_than_cells_is_refused(grid):
    start = entry_cell(grid, *DOCK)
    covered = grid.navigable.copy()
    covered[start[1], start[0]] = False
    with pytest.raises(ParameterError, match="2 vehicles for 1 cells"):
        divide(grid, [start, start], launch_latlons=[DOCK, DOCK], options=OPTIONS, covered=covered)


def test_an_rtl_share_returns_to_its_own_dock(grid):
    from gbnn_mission.fleet.assign import missions_home
    opts = MissionOptions(depth=3, end="rtl")
    start = entry_cell(grid, *DOCK)
    fp = divide(grid, [start] * 2, launch_latlons=[DOCK] * 2, options=opts)
    vp = fp.vehicles[0]
    assert missions_home(grid, vp, opts, DOCK) is vp.plan.missions  # its launch point is its dock
    assert missions_home(grid, vp, OPTIONS, (-42.8790, 147.3300)) is vp.plan.missions  # no rtl end
    home = (-42.87960, 147.33020)  # another dock beside it
    back = missions_home(grid, vp, opts, home)
    last = [it for it in back[-1].items if it.has_position][-1]
    assert (round(last.lat, 6), round(last.lon, 6)) == (round(home[0], 6), round(home[1], 6))
    assert back[0].items[0].lat == pytest.approx(home[0]) and back[0].items[0].lon == pytest.approx(home[1])
    for m in back:
        check_mission_seq(m)
