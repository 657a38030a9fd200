"""The reference motion: polynomials in time, timing laws along the path, the pose
reference the controller tracks and the TOPP-RA speed profile of the path.

May import: planner.core, planner.spec, planner.model."""
