"""Geo input: survey and obstacle readers (GeoJSON, KML, QGC .plan fence), UTM zone choice, and
the gridding of a survey into the planner's cells (see :mod:`gbnn_mission.geo.gridding`)."""
