"""The controller laws by name: the registry the option table's ``--controller`` choices
and the controller factory (:func:`planner.control.registry.make_controller`) read.

Adding a law is one entry here and one module in ``planner/control`` whose class
implements :class:`planner.control.base.Controller`; the backends, the kernel glue and
the search take it from there. Imports nothing of the project.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Law:
    """One torque law.

    Attributes:
        module: the module of its controller class.
        cls: the class name.
        space: ``"task"`` (gains per task component) or ``"joint"`` (gains per joint).
        summary: one line for ``plan --help``.
    """

    module: str
    cls: str
    space: str
    summary: str


LAWS: dict[str, Law] = {
    "jtpd": Law("planner.control.jtpd", "JtPDController", "task",
                "the paper's J^T-PD with gravity compensation"),
    "osc": Law("planner.control.osc", "OscController", "task",
               "operational-space control with feed-forward"),
    "jpd": Law("planner.control.joint", "JointPDController", "joint",
               "joint PD with gravity compensation on the IK joint reference"),
    "ctc": Law("planner.control.joint", "ComputedTorqueController", "joint",
               "computed torque on the IK joint reference"),
    "jtc": Law("planner.control.jtc", "JointTrajectoryController", "joint",
               "ros2_control's joint_trajectory_controller effort law: PID per joint plus "
               "velocity feed-forward on the IK joint reference, no model"),
}
CONTROLLERS = tuple(LAWS)
