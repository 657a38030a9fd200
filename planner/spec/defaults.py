"""The default of every plan setting, by dotted key (``controller.kp``, ``search.seed``).

The option table (:mod:`planner.spec.options`) shows them in ``plan --help`` and the keyword
API; the TOML layers (:mod:`planner.spec.config`) are merged on top of them. Imports
nothing of the project.
"""

from __future__ import annotations

from typing import Any

DEFAULTS: dict[str, Any] = {
    "robot.urdf": None,
    "robot.name": None,
    "robot.frame": None,
    "robot.base_frame": None,
    "robot.components": None,
    "robot.lock": {},
    "robot.package_dirs": None,
    "robot.chain": None,
    "robot.srdf": None,
    "robot.group": None,
    "limits": {},
    "task.order": 5,
    "task.timing": "poly",
    "task.q0": None,
    "task.start_pose": None,
    "task.goal": None,
    "task.goal_q": None,
    "task.v0": None,
    "task.vf": None,
    "task.a0": None,
    "task.af": None,
    "controller.law": "jtpd",
    "controller.gains": "auto",
    "controller.kp": None,
    "controller.kd": None,
    "controller.null_damping": None,
    "controller.omega": None,
    "controller.zeta": None,
    "controller.rate": 1000.0,
    "simulation.substeps": 1,
    "simulation.integrator": "heun",
    "simulation.settle": 1.0,
    "simulation.backend": "auto",
    "arrival.position": 5e-3,
    "arrival.orientation": 1e-2,
    "arrival.velocity": 5e-2,
    "search.t_min": 0.2,
    "search.t_max": 5.0,
    "search.population": 20,
    "search.generations": 20,
    "search.elites": 5,
    "search.tolerance": 1e-8,
    "search.stall_generations": 0,
    "search.seed": 1,
    "search.polish_resolution": 1e-4,
    "search.objective": "arrival",
}
