"""No-go areas drawn by their cause: a chart's classes and the bathymetry's shallow water each in
their own colour in the PNG (and its legend), and their own layer in the HTML map (checked in the
headless chromium of tests/report/browser.py)."""

from __future__ import annotations

import io

import numpy as np
import pytest

from gbnn_mission.geo.survey import Obstacle, Survey
from gbnn_mission.mission.build import MissionOptions
from gbnn_mission.pipeline import plan_survey
from gbnn_mission.report.causes import COLOURS, colour, legend_label
from gbnn_mission.report.mapplot import render_png
from gbnn_mission.report.webmap import plan_data, render_html
from tests.conftest import EXAMPLES
from tests.geo.seabed_files import LAND, SHALLOW
from tests.report.browser import open_page


@pytest.fixture(scope="module")
def layers():
    s = Survey.from_file(EXAMPLES / "harbour.survey.geojson")
    s = s.with_obstacles([Obstacle(LAND, 0.0, "enc, LNDARE feature 0", "LNDARE (land)"),
                          Obstacle(SHALLOW, 0.0, "depths.tif: shallower than 4 m", "shallow water")])
    return plan_survey(s, cell_size=8, options=MissionOptions(depth=3)).layers


def test_colours_and_labels():
    assert colour("shallow water") != colour("LNDARE (land)") != colour("obstacle")
    assert colour("something new") == COLOURS["obstacle"]
    assert legend_label("shallow water") == "no-go: shallow water"


def _has_colour(img: np.ndarray, hex_colour: str, alpha: float = 0.45, under=(1.0, 1.0, 1.0)) -> int:
    """Pixels of ``hex_colour`` blended at ``alpha`` over ``under`` (the survey's fill, or white)."""
    c = np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    want = alpha * c + (1 - alpha) * np.asarray(under)
    return int(np.count_nonzero(np.all(np.abs(img[..., :3] - want) < 0.02, axis=-1)))


def test_png_fills_each_cause_in_its_colour(layers):
    import matplotlib.image as mpimg
    img = mpimg.imread(io.BytesIO(render_png(layers)), format="png")
    water = tuple(int("cfe8ff"[i:i + 2], 16) / 255 for i in (0, 2, 4))
    for cause in ("LNDARE (land)", "shallow water"):
        assert _has_colour(img, colour(cause), under=water) > 200, cause


def test_html_data_carries_each_cause_and_colour(layers):
    data = plan_data(layers)
    got = {(k["cause"], k["colour"]) for k in data["keepouts"]}
    assert ("shallow water", COLOURS["shallow water"]) in got and ("LNDARE (land)", COLOURS["LNDARE (land)"]) in got


@pytest.mark.browser
def test_html_draws_a_layer_per_cause(browser, layers, tmp_path):
    f = tmp_path / "causes.html"
    f.write_text(render_html(layers), encoding="utf-8")
    page, watch = open_page(browser, f.as_uri(), tiles="offline")
    try:
        page.wait_for_function("window.gbnnMap && window.gbnnMap.counts")
        control = page.locator(".leaflet-control-layers").text_content()  # (collapsed)
        assert "No-go: shallow water" in control and "No-go: LNDARE (land)" in control, control
        legend = page.locator(".gbnn-legend").inner_text()
        assert "no-go: shallow water" in legend and "no-go: LNDARE (land)" in legend, legend
        fills = {page.locator("path.gbnn-grown").nth(i).get_attribute("fill")
                 for i in range(page.locator("path.gbnn-grown").count())}
        assert {COLOURS["shallow water"], COLOURS["LNDARE (land)"]} <= fills, fills
        assert watch.errors == []
    finally:
        page.context.close()
