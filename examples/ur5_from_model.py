"""Plan a UR5 loaded by example_robot_data, with the project's default UR5 task.

    python examples/ur5_from_model.py
"""

import example_robot_data

import planner

model = example_robot_data.load("ur5").model  # a pinocchio.Model
task = planner.task_options("ur5")  # frame, q0, goal_q, gains of planner/tasks/ur5.toml

result = planner.plan(model, **task, seed=1)

print(f"T_f = {result.t_f:.4f} s on the {result.backend} backend")
print(f"active: {result.active.joint} {result.active.quantity} at t = {result.active.time:.3f} s")
q, v, tau = result.sample(result.t_f / 2)
print("joint torques half-way [N m]:", " ".join(f"{x:.2f}" for x in tau))
