"""The default of every plan setting, by dotted key (``controller.kp``, ``search.seed``).

Derived from the option table (:data:`planner.spec.options.OPTIONS`, which owns each
option's default) plus the few keys that are not options (``robot.urdf``,
``robot.name``); the TOML layers (:mod:`planner.spec.config`) are merged on top of them.
Imports nothing of the project but the option table (which imports nothing).
"""

from __future__ import annotations

from typing import Any

from planner.spec.options import OPTIONS

# Specification keys that are no option of the table: given as --urdf/--robot or a
# planner.plan() positional argument and its name= keyword.
# scene.obstacle: a task file's [[scene.obstacle]] tables; task.segments: its [[segment]].
NOT_OPTIONS: dict[str, Any] = {"robot.urdf": None, "robot.name": None, "scene.obstacle": None,
                               "task.segments": None}

DEFAULTS: dict[str, Any] = {
    **NOT_OPTIONS,
    **{o.key: o.default for o in OPTIONS if o.key},
}
