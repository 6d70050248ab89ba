"""Kept for service/handover.py's import: the part and its rules are gbnn_mission/replan/progress.py."""

from gbnn_mission.replan.progress import Part, last_waypoint, legs_clear  # noqa: F401
