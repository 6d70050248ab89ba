"""Kept for service/handover.py's import: the views are gbnn_mission/export/views.py."""

from gbnn_mission.export.views import mission_items  # noqa: F401
