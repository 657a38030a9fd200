"""Minimum motion time of the planar arm for several goals (x, y [m], heading [rad]).

    python examples/goal_sweep.py
"""

import planner

GOALS = [(-1.2, 0.78, 2.618), (-0.8, 1.2, 2.2), (0.5, 1.8, 1.6), (1.5, 0.2, 0.2)]

print(f"{'goal (x, y, theta)':>24}  {'T_f [s]':>8}  active constraint")
for goal in GOALS:
    try:
        r = planner.plan("planar3", order=5, goal=goal, seed=1)
    except planner.NoFeasiblePlan as exc:
        print(f"{str(goal):>24}  {'-':>8}  none feasible: {exc.broken}")
        continue
    except planner.InputError as exc:  # for example a goal out of reach
        print(f"{str(goal):>24}  {'-':>8}  {exc}")
        continue
    print(f"{str(goal):>24}  {r.t_f:8.4f}  {r.active.joint} {r.active.quantity}")
