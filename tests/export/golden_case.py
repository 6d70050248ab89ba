"""The golden case: the bundled harbour example at 10 m cells, 3 m depth, 0.8 m/s, split into
parts of at most 40 items. Regenerate the golden files (after a deliberate format change) with
``.venv/bin/python -m tests.export.golden_case``."""

from pathlib import Path

from gbnn_mission.export import render_outputs
from gbnn_mission.geo.survey import Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import plan_survey
from tests.conftest import EXAMPLES

GOLDEN = Path(__file__).resolve().parent / "golden"
START = (-42.87953005, 147.33073155)


def golden_plan():
    s = Survey.from_file(EXAMPLES / "harbour.survey.geojson",
                         obstacles=[EXAMPLES / "harbour.obstacles.geojson"], clearance=1)
    # the route through the cell centres (edges=None): the golden files pin the file formats, and
    # the edge stage (path/swath.py, tested in tests/path and tests/test_swept_water.py) only
    # moves and adds waypoints, written by the same writers
    return plan_survey(s, cell_size=10, start_latlon=START,
                       options=MissionOptions(depth=3, speed=0.8, max_items=40, name="harbour"), edges=None)


def golden_outputs(folder: Path):
    plan = golden_plan()
    return plan, render_outputs([folder / "harbour.waypoints", folder / "harbour.plan"], plan.layers,
                                plan.fence, cruise_speed=0.8)


if __name__ == "__main__":
    _, files = golden_outputs(GOLDEN)
    for path, text in files.items():
        path.write_text(text)
        print(path)
