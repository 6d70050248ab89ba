"""Replanning the rest of a survey while a vehicle sails it: what it has covered (its track), the
obstacles that arrived (dynamic obstacles and the free cells they leave), and the remainder planned
from where it is. Pure computation: the service (gbnn_mission.service) drives it."""
