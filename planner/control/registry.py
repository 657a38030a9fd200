"""The controller of a law by name, from the registry :data:`planner.spec.laws.LAWS`."""

from __future__ import annotations

import importlib

from planner.control.base import Controller, Gains
from planner.core.exceptions import ConfigError
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace
from planner.spec.laws import CONTROLLERS, LAWS


def law_class(law: str) -> type[Controller]:
    """The :class:`Controller` subclass of ``law``.

    Raises:
        ConfigError: an unknown law.
    """
    entry = LAWS.get(law)
    if entry is None:
        raise ConfigError(f"controller {law!r}: choose one of {', '.join(CONTROLLERS)}")
    cls = getattr(importlib.import_module(entry.module), entry.cls)
    if not (isinstance(cls, type) and issubclass(cls, Controller)) or cls.law != law:
        raise TypeError(f"{entry.module}.{entry.cls} does not implement the {law} law")
    return cls


def make_controller(law: str, robot: RobotModel, task: TaskSpace, gains: Gains,
                    problem=None) -> Controller:
    """The controller of ``law`` (one of :data:`CONTROLLERS`); ``problem`` gives the
    joint-space laws their joint path (start, goal, q0).

    Raises:
        ConfigError: an unknown law.
    """
    return law_class(law)(robot, task, gains, problem)
