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
    "solve": "solve",
    "Plan": "config",
    "PlanResult": "result",
    "Margin": "constraints",
    "RobotModel": "robot",
    "PlannerError": "exceptions",
    "InputError": "exceptions",
    "ConfigError": "exceptions",
    "UnknownName": "exceptions",
    "URDFError": "exceptions",
    "NoFeasiblePlan": "exceptions",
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
    from .api import build_plan, compare, plan, task_options  # noqa: F401
    from .config import Plan  # noqa: F401
    from .constraints import Margin  # noqa: F401
    from .exceptions import (  # noqa: F401
        ConfigError,
        InputError,
        NoFeasiblePlan,
        PlannerError,
        UnknownName,
        URDFError,
    )
    from .result import PlanResult  # noqa: F401
    from .robot import RobotModel  # noqa: F401
    from .solve import solve  # noqa: F401
