"""The worked suite of docs/robots.md (examples/suite/): its task files name robots
without a default task, and every job builds a plan (no search here)."""

from __future__ import annotations

import argparse

from planner.build import build
from planner.cli.compare import get_argument_parser, jobs_from_args
from planner.spec import config
from planner.suite import task_spec
from tests.conftest import ROOT

SUITE = ROOT / "examples" / "suite" / "suite.toml"


def test_the_example_suite_builds_every_job():
    args = get_argument_parser().parse_args(["--suite", str(SUITE), "--orders", "5"])
    assert isinstance(args, argparse.Namespace)
    jobs = jobs_from_args(args)
    assert [j.robot for j in jobs] == ["planar3", "scara4", "double_pendulum_continuous"]
    for job in jobs[1:]:
        plan = build(config.merge(task_spec(job.task), {"task.order": 5}))
        assert plan.problem.robot.nv == len(plan.q0_dofs)
    assert config.task_file("scara4") is None  # no default task: the file is needed
