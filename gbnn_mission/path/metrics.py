"""The survey-grade figures of a plan's route, in cells (numpy only: ``plan-grid`` reports them
without loading the geo stack)."""

from __future__ import annotations

from gbnn_mission.path.route import Route


def path_metrics(result, route: Route) -> dict:
    """The survey-grade figures of a plan (``result``: a planner's PlanResult), in cells:
    ``path_length`` (the route), ``length_per_cell`` (path length / covered cells),
    ``diagonal_moves`` (of the planner's cell path), ``route_turns`` (heading changes of the route
    over 1 degree), ``transit_length``."""
    covered = result.covered_cells
    length = route.length
    return {
        "path_length": length,
        "length_per_cell": length / covered if covered else 0.0,
        "diagonal_moves": result.diagonal_steps,
        "route_turns": route.turns(),
        "transit_length": route.transit_length,
    }
