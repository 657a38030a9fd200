"""Plan the paper's planar arm and plot its joint torques against the effort limits.

    python examples/planar3_torques.py [OUT.png]
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import planner  # noqa: E402

result = planner.plan("planar3", order=5)
limits = result.plan.problem.robot.limits

fig, ax = plt.subplots(figsize=(7, 3.5))
for j, name in enumerate(result.joint_names):
    line, = ax.plot(result.t, result.tau[:, j], label=name)
    ax.axhline(limits.effort[j], color=line.get_color(), linestyle=":", linewidth=0.8)
ax.axvline(result.t_f, color="grey", linestyle="--", label=f"T_f = {result.t_f:.3f} s")
ax.set(xlabel="t [s]", ylabel="torque [N m]", title="planar3, quintic: controller torques")
ax.legend(fontsize=8)
out = sys.argv[1] if len(sys.argv) > 1 else "planar3-torques.png"
fig.savefig(out, dpi=120, bbox_inches="tight")
print(f"T_f = {result.t_f:.4f} s; wrote {out}")
