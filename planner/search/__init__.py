"""The search of the timing: the genetic algorithm, the Pareto search and parallel
evaluation.

May import: every folder below (core ... baselines), never output or cli."""
