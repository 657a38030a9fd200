"""Controller laws: the controller interface, the laws that implement it and their gains.

May import: planner.core, planner.spec, planner.model, planner.reference."""
