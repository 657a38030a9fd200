"""Minimum motion time of end-effector trajectories under closed-loop control.

A URDF is loaded into Pinocchio, a polynomial task-space reference is tracked by a
J^T-PD controller with gravity compensation in simulation, and a genetic algorithm
(pymoo) searches the smallest motion time T_f whose *simulated* motion respects every
joint position, velocity and torque limit and arrives at the goal::

    import planner
    result = planner.plan("planar3", order=5)
    print(f"T_f = {result.t_f:.4f} s, active: {result.active.joint} {result.active.quantity}")

See ``docs/api.md``. The names below load on first use, so that ``plan --help`` does not
import Pinocchio.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS = {
    "plan": "api",
    "build_plan": "api",
    "compare": "api",
    "task_options": "api",
    "solve": "run",
    "Plan": "search.plan",
    "PlanResult": "output.result",
    "Margin": "evaluation.constraints",
    "RobotModel": "model.robot",
    "PlannerError": "core.exceptions",
    "InputError": "core.exceptions",
    "ConfigError": "core.exceptions",
    "UnknownName": "core.exceptions",
    "URDFError": "core.exceptions",
    "NoFeasiblePlan": "core.exceptions",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'planner' has no attribute '{name}'")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # pragma: no cover
    from planner.api import build_plan, compare, plan, task_options  # noqa: F401
    from planner.core.exceptions import (  # noqa: F401
        ConfigError,
        InputError,
        NoFeasiblePlan,
        PlannerError,
        UnknownName,
        URDFError,
    )
    from planner.evaluation.constraints import Margin  # noqa: F401
    from planner.model.robot import RobotModel  # noqa: F401
    from planner.output.result import PlanResult  # noqa: F401
    from planner.run import solve  # noqa: F401
    from planner.search.plan import Plan  # noqa: F401
