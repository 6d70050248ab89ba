"""The path stage: the planner's cell path -> the route a vehicle sails (legs, transits pulled taut)."""
