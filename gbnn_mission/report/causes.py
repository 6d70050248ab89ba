"""The colour of a no-go area by its cause, shared by the PNG and the HTML map: obstacles red (as
before), a chart's classes (geo/charts.py) and the bathymetry's no-go water (geo/bathymetry.py)
each their own."""

from __future__ import annotations

OBSTACLE = "#e45756"
COLOURS = {
    "obstacle": OBSTACLE,
    "island": "#b07aa1",
    "LNDARE (land)": "#8c6d31",
    "UWTROC (rock)": "#7b4173",
    "WRECKS (wreck)": "#393b79",
    "OBSTRN (obstruction)": "#843c39",
    "DEPARE (shallow depth area)": "#e7ba52",
    "shallow water": "#ff7f0e",
    "beyond --max-depth": "#17becf",
    "no depth data": "#7f7f7f",
}


def colour(cause: str) -> str:
    """The fill colour of ``cause`` (an unknown cause is drawn as an obstacle)."""
    return COLOURS.get(cause, OBSTACLE)


def legend_label(cause: str) -> str:
    """What the legend says for ``cause``."""
    return "obstacles grown by their clearance" if cause == "obstacle" else f"no-go: {cause}"
