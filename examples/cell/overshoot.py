"""The pick of examples/cell, open loop against the executed motion (docs/work-cells.md).

Plans the cell without the part on the table and with it. At the faster plan's timing
the reference, tracked perfectly (the IK of every tick, as an open-loop planner would
assume), keeps 12.5 mm from the part; the simulated closed loop overshoots the pick
pose and comes closer than the 10 mm clearance, so the planner slows the descent.

    python examples/cell/overshoot.py          # two plans, about a minute
"""

from pathlib import Path

import numpy as np
import pinocchio as pin

import planner
from planner.scene.obstacles import load_scene

HERE = Path(__file__).resolve().parent
others = [o.to_dict() for o in load_scene(HERE / "scene.toml").obstacles if o.name != "part"]
free = planner.plan("ur5", config=HERE / "ur5_cell.toml", scene=others)
cell = planner.plan("ur5", config=HERE / "ur5_cell.toml")
p = cell.plan.problem
robot, cm, dt = p.robot, p.collision, p.settings.dt
candidate = (free.t_f, *free.shape)  # the faster timing, in the cell with the part
executed = p.clearance(p.rollout(candidate))

ref = p.reference(free.t_f, free.shape)  # its perfect tracking: IK at every tick
positions, rotations, _ = ref.sample(dt, p.settings.n_ticks(free.t_f) + 1)
q, path = robot.q_from_dofs(cell.plan.q0_dofs), []
for pos, rot in zip(positions, rotations, strict=True):
    for _ in range(3):
        now = robot.frame_pose(q)
        err = np.r_[pos - now.translation, pin.log3(rot @ now.rotation.T)]
        q = pin.integrate(robot.model, q, np.linalg.lstsq(robot.frame_jacobian(q), err,
                                                          rcond=None)[0])
    path.append(robot.dofs_from_q(q))
path = np.array(path)
open_loop = cm.clearance_of(path, np.gradient(path, dt, axis=0), dt)

print(f"without the part: T_f = {free.t_f:.4f} s, active: {free.active.joint} "
      f"{free.active.quantity}")
print(f"at that timing, with the part: reference (perfect tracking) "
      f"{1e3 * open_loop.distance:.1f} mm from {'/'.join(open_loop.bodies)}, "
      f"simulated {1e3 * executed.peak:.1f} mm ({'/'.join(executed.bodies)}), clearance "
      f"{1e3 * cm.clearance:g} mm")
print(f"with the part: T_f = {cell.t_f:.4f} s (+{cell.t_f - free.t_f:.3f} s), clearance "
      f"{1e3 * [m for m in cell.feasibility.margins if m.quantity == 'clearance'][0].peak:.1f}"
      f" mm; segments " + ", ".join(f"{s['label']} {s['duration_s']:.3f} s"
                                    for s in cell.segments()))
