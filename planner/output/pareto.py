"""Results of the Pareto search and of a minimised criterion: the front's points, each
point's recorded plan result, their summaries and JSON (``docs/pareto.md``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.evaluation import objectives as obj
from planner.evaluation.evaluator import Evaluator
from planner.search.pareto import Criteria, FrontPoint
from planner.search.plan import Plan
from planner.search.points import DecisionSpace, PointEvaluation, point_plan

if TYPE_CHECKING:
    pass



@dataclass
class ParetoResult:
    """A Pareto front of closed-loop motions.

    Attributes:
        plan: the resolved plan.
        space: the decision space.
        criteria: the objectives and bounds.
        points: the front, nondominated and feasible, by increasing first objective.
        hypervolume: of the front against ``hv_reference`` (pymoo.indicators.hv).
        hv_reference: reference point: 1.1 x the largest value on the front per
            objective (give your own to :func:`hypervolume` to compare runs).
        evaluated: every distinct evaluation, in order.
        history: per generation: evaluations, front size, feasible share.
        algorithm: "NSGA-II", "NSGA-III" or "GA".
        polish_steps: bisection steps of the minimum-time end.
        wall_time_s: [s].
        where: where the population was simulated.
    """

    plan: Plan
    space: DecisionSpace
    criteria: Criteria
    points: list[FrontPoint]
    hypervolume: float
    hv_reference: np.ndarray
    evaluated: list[PointEvaluation] = field(repr=False)
    history: list[dict[str, Any]] = field(default_factory=list, repr=False)
    algorithm: str = "NSGA-II"
    polish_steps: int = 0
    wall_time_s: float = 0.0
    where: str = "this process"

    @property
    def values(self) -> np.ndarray:
        """Objective values of the front, (points, objectives)."""
        return np.array([[p.objectives.value(n) for n in self.criteria.objectives]
                         for p in self.points])

    @property
    def min_time_index(self) -> int:
        """Index of the point with the smallest ``time`` criterion (the arrival time,
        or T_f under ``--objective reference``; ties: the shorter T_f)."""
        return min(range(len(self.points)),
                   key=lambda i: (self.points[i].objectives.time, self.points[i].t_f))

    def extremes(self) -> dict[str, int]:
        """Per objective, the index of the point minimising it (ties: shortest T_f)."""
        out = {}
        for j, name in enumerate(self.criteria.objectives):
            out[name] = int(np.lexsort(([p.t_f for p in self.points], self.values[:, j]))[0])
        return out

    def point_plan(self, index: int) -> Plan:
        """The plan of one point (its gains applied)."""
        return point_plan(self.plan, self.space, self.points[index].x)

    def point_result(self, index: int):
        """The :class:`~planner.output.result.PlanResult` of one point (re-simulated, recorded)."""
        return point_result(self.plan, self.space, self.points[index].x)

    def summary(self) -> str:
        """Human-readable report."""
        p = self.plan.problem
        names = self.criteria.objectives
        lines = [
            f"robot {p.robot.name} ({p.robot.nv} DOF), {self.algorithm} over "
            f"{', '.join(self.space.names)}; objectives {', '.join(names)}",
            f"front: {len(self.points)} feasible closed-loop motions from "
            f"{len(self.evaluated)} simulations ({self.where}), {self.wall_time_s:.2f} s wall",
            f"hypervolume {self.hypervolume:.6g} (reference "
            f"{', '.join(f'{v:.4g}' for v in self.hv_reference)})",
        ]
        if self.criteria.bounds:
            lines.append("bounds: " + ", ".join(
                f"{n} <= {b:g} {obj.UNITS[n]}" for n, b in self.criteria.bounds))
        m = self.points[self.min_time_index]
        lines.append(f"minimum-time point: T_f = {m.t_f:.6f} s ({self.polish_steps} polish "
                     f"steps), arrival {m.arrival_time:.3f} s")
        head = "  ".join(f"{n:>12}" for n in self.space.names + [*names, "arrival"])
        lines.append(f"  {head}  active")
        for pt in self.points:
            vals = [*pt.x, *(pt.objectives.value(n) for n in names), pt.arrival_time]
            row = "  ".join(f"{v:12.6g}" for v in vals)
            lines.append(f"  {row}  {pt.active.joint} {pt.active.quantity}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The front and how it was found (``docs/pareto.md``)."""
        spec = self.plan.spec
        p = self.plan.problem
        return {
            "schema": "cl-planner/pareto-front",
            "version": 1,
            "inputs": {
                "robot": p.robot.name,
                "urdf": str(p.robot.urdf_path),
                "components": list(p.task.components),
                "order": p.order,
                "q0": self.plan.q0_dofs.tolist(),
                "goal_q": self.plan.goal_q_dofs.tolist(),
                "controller": p.gains.to_dict(),
                "timing": p.timing,
                "objective": p.objective,
                "search": {k.split(".", 1)[1]: spec[k] for k in spec if k.startswith("search.")},
            },
            "pareto": {
                "algorithm": self.algorithm,
                "objectives": list(self.criteria.objectives),
                "units": {n: obj.UNITS[n] for n in obj.NAMES},
                "bounds": dict(self.criteria.bounds),
                "decision_variables": [
                    {"name": v.name, "lower": v.lower, "upper": v.upper, "unit": v.unit}
                    for v in self.space.variables
                ],
                "stability_budget": None if math.isinf(self.space.budget) else self.space.budget,
                "hypervolume": self.hypervolume,
                "hv_reference": self.hv_reference.tolist(),
                "simulations": len(self.evaluated),
                "polish_steps": self.polish_steps,
                "min_time_index": self.min_time_index,
                "extremes": self.extremes(),
                "wall_time_s": self.wall_time_s,
                "evaluated_on": self.where,
            },
            "front": [pt.to_dict(self.space) for pt in self.points],
            "history": self.history,
        }

    def write_json(self, path) -> None:
        """Write :meth:`to_dict` atomically."""
        import json

        from planner.core.io import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False))


def point_result(plan: Plan, space: DecisionSpace, x: Sequence[float], wall: float = 0.0,
                 evaluator: Evaluator | None = None):
    """The recorded :class:`~planner.output.result.PlanResult` of decision vector ``x`` (the
    same lockstep steps as the search, so the same numbers), simulated on ``evaluator``'s
    backend (default: a new evaluator); the result counts the evaluator's simulations."""
    from planner.output.result import PlanResult
    from planner.search.ga import SearchResult

    sub = point_plan(plan, space, x)
    problem = sub.problem
    evaluator = evaluator or Evaluator(plan.problem)
    t_f = space.duration(x)
    shape = space.shape(x)
    rollout = problem.rollout((t_f, *shape) if shape else t_f, record=True,
                              backend=evaluator.backend)
    feasibility = problem.check(rollout)
    search = SearchResult(t_f, feasibility.feasible, [], [], t_f, 0,
                          objective=problem.objective, best_shape=shape)
    error = evaluator.margin_error(rollout, feasibility, shape, problem)
    return PlanResult.create(sub, search, rollout, feasibility, wall,
                             simulations=evaluator.simulations, margin_error=error,
                             backend=evaluator.backend.name)


@dataclass
class Optimum:
    """The result of :func:`minimise`: the best point and its recorded motion.

    Attributes:
        point: the optimum.
        result: its :class:`~planner.output.result.PlanResult`.
        criteria: objective and bounds.
        space: the decision space.
        simulations: distinct evaluations.
        polish_steps: bisection steps in T_f (time only).
    """

    point: FrontPoint
    result: Any
    criteria: Criteria
    space: DecisionSpace
    simulations: int
    polish_steps: int

    def to_dict(self) -> dict[str, Any]:
        """The plan-result JSON with ``result.objectives`` and ``result.minimise`` added."""
        d = self.result.to_dict()
        d["result"]["objectives"] = self.point.objectives.to_dict()
        d["result"]["minimise"] = {
            "objective": self.criteria.objectives[0],
            "bounds": dict(self.criteria.bounds),
            "bound_margins": dict(self.point.bound_margins),
            "decision": dict(zip(self.space.names, map(float, self.point.x), strict=True)),
            "simulations": self.simulations,
            "polish_steps": self.polish_steps,
        }
        return d

    def summary(self, cli: bool = False) -> str:
        """The plan summary and a line of criteria."""
        o = self.point.objectives
        name = self.criteria.objectives[0]
        crit = ", ".join(f"{n} {o.value(n):.6g} {obj.UNITS[n]}" for n in obj.NAMES)
        n = self.result.simulations
        search = f"minimised {name}; {self.polish_steps} polish simulations"
        text = self.result.summary(cli, search=search).replace(
            f"; {n} simulations,", f"; {self.simulations} simulations,")
        lines = [text, f"minimised {name}: {crit}"]
        if self.criteria.bounds:
            lines.append("bounds: " + ", ".join(
                f"{n} <= {b:g} ({100 * m:.2f} % free)"
                for (n, b), (_, m) in zip(self.criteria.bounds, self.point.bound_margins,
                                          strict=True)))
        if self.space.optimise_gains:
            kp, kd = self.space.gain_scales(self.point.x)
            lines.append(f"gain scales: Kp x {kp:.4g}, Kd x {kd:.4g}")
        return "\n".join(lines)

    def write_json(self, path) -> None:
        """Write :meth:`to_dict` atomically."""
        import json

        from planner.core.io import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False))
