"""Judging a simulated motion: constraints, arrival and overshoot, optimality criteria,
the planning problem and the evaluator that simulates candidates.

May import: core, spec, model, reference, control, sim."""
