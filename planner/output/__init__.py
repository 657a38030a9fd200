"""Results and their outputs: the plan result and its JSON, trajectory files, the HTML page,
the figures and the Pareto front's files.

May import every folder below (core ... search); never cli."""
