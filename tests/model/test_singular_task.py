"""A singular task space names what depends on what and the set to control instead (issue
22, item 4), and the set it names does plan."""

import pytest

from planner import build_plan
from planner.cli.plan import main
from planner.core.exceptions import EXIT_BAD_INPUT
from tests.conftest import ROOT

LIFT6 = str(ROOT / "urdf" / "examples" / "lift6.urdf")
START = ["0.2", "0", "0.3", "1", "0", "0.5"]  # wrist roll at 0: two axes line up
GOAL = ["0.45", "0.8", "0.1", "1.3", "0.5", "0.2"]


@pytest.mark.parametrize("law", ["jtpd", "osc"])  # both invert the task-space inertia
def test_the_singular_components_and_a_regular_set_are_named(capsys, law):
    code = main(["--urdf", LIFT6, "--q0", *START, "--goal-q", *GOAL, "--quiet",
                 "--controller", law])  # the default (ctc, joint space) plans it
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_BAD_INPUT and len(err) == 1
    line = err[0]
    assert "is singular on the joint line" in line
    assert "the lost direction combines" in line
    chosen = line.split("(--components ")[1].rstrip(")")
    assert len(chosen.split(",")) == 5
    # the set named plans: the search runs with it
    plan = build_plan(LIFT6, q0=[float(x) for x in START], goal_q=[float(x) for x in GOAL],
                      components=chosen, population=4, generations=1, elites=1,
                      controller=law)
    assert plan.problem.task.components == tuple(chosen.split(","))


def test_by_default_the_joint_space_law_takes_the_singular_start():
    """No --controller and no task file: ctc on the IK joint path of the line, which exists
    (the joint line is regular), so the singular task Jacobian does not stop the plan
    (limit-bound at T_f 1.392 s, lift velocity, docs/robots.md "Default controller")."""
    plan = build_plan(LIFT6, q0=[float(x) for x in START], goal_q=[float(x) for x in GOAL])
    assert plan.problem.controller_law == "ctc" and plan.law_choice.startswith("no task file")
