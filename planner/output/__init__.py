"""Results and their outputs: the plan result and its JSON, trajectory files (and the ROS 2
bag and action goal), the HTML page, the figures, the Pareto front's files, and the MuJoCo
cross-check of a result.

May import every folder below (core ... search); never cli."""
