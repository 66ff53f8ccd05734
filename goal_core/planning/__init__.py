"""Planning: geodesic distance fields (FMM), local steps, actions and waypoint policies."""
