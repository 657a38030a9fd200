"""The public names of ``planner`` stay what they are (issue 21, item 6).

A submodule import binds the submodule as an attribute of its package, so a public name
equal to a submodule name would be replaced by the module the first time that module is
imported (``planner.solve`` was the module ``planner/solve.py`` after one ``plan()``).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import subprocess
import sys
from pathlib import Path

import planner

ROOT = Path(__file__).resolve().parent.parent
TINY = {"population": 6, "elites": 1, "generations": 1}
FUNCTIONS = ("plan", "build_plan", "solve", "compare", "task_options")
CLASSES = ("Plan", "PlanResult", "Margin", "RobotModel")
ERRORS = ("PlannerError", "InputError", "ConfigError", "UnknownName", "URDFError",
          "NoFeasiblePlan")


def test_the_lists_cover_every_public_name():
    assert set(planner.__all__) - {"__version__"} == {*FUNCTIONS, *CLASSES, *ERRORS}


def test_no_public_name_is_a_submodule_name():
    submodules = {m.name for m in pkgutil.iter_modules(planner.__path__)}
    assert submodules  # the package's own folders and modules
    assert not set(planner.__all__) & submodules


def _defined_where_exported(name: str):
    module = importlib.import_module(f"planner.{planner._EXPORTS[name]}")
    return getattr(module, name)


def test_public_names_stay_the_functions_after_planning():
    result = planner.plan("planar3", **TINY)
    assert result.t_f > 0
    for name in planner.__all__:
        if name == "__version__":
            continue
        value = getattr(planner, name)
        assert not inspect.ismodule(value), name
        assert value is _defined_where_exported(name), name
    for name in FUNCTIONS:
        assert inspect.isfunction(getattr(planner, name)), name
    for name in CLASSES:
        assert inspect.isclass(getattr(planner, name)), name
    for name in ERRORS:
        assert issubclass(getattr(planner, name), planner.PlannerError), name
    assert isinstance(result, planner.PlanResult)
    assert isinstance(result.plan, planner.Plan)
    assert isinstance(result.active, planner.Margin)
    assert isinstance(result.plan.problem.robot, planner.RobotModel)


def test_every_public_function_can_be_called_after_planning():
    planner.plan("planar3", **TINY)
    options = planner.task_options("planar3")
    assert "q0" in options
    plan = planner.build_plan("planar3", **TINY)
    assert isinstance(plan, planner.Plan)
    assert planner.solve(plan).t_f > 0
    assert planner.solve(plan).t_f > 0  # and again: solve is still the function
    rows = planner.compare(["planar3"], orders=(3,), population=6, generations=1, elites=1,
                           bounds=False)
    assert len(rows) == 1
    assert inspect.isfunction(planner.solve) and inspect.isfunction(planner.plan)


def test_in_a_fresh_interpreter_solve_is_the_function_after_plan():
    # The reproduction, in a process that has imported nothing else.
    code = ("import planner, inspect; planner.plan('planar3', population=6, elites=1, "
            "generations=1); print(inspect.isfunction(planner.solve), "
            "inspect.isfunction(planner.plan), inspect.isfunction(planner.build_plan))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True, timeout=300)
    assert out.stdout.split() == ["True", "True", "True"]
