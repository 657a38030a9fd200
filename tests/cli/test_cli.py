"""`plan` end to end on planar3, for both orders."""

import json
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from planner import build as config
from planner.cli.plan import get_argument_parser, main
from planner.control.base import Gains
from planner.evaluation.problem import PlanningProblem
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace
from planner.sim.types import SimulationSettings
from planner.spec import config as spec_config
from tests.conftest import PLANAR3, python_output, subprocess_env

QUICK = ["--population", "8", "--generations", "4", "--elites", "2", "--t-min", "1.0",
         "--t-max", "3.0", "--quiet"]


@pytest.mark.parametrize("order", [3, 5])
def test_plan_end_to_end(order, tmp_path, capsys):
    out = tmp_path / "result.json"
    code = main(["--urdf", str(PLANAR3), "--order", str(order), "--json", str(out), *QUICK])
    assert code == 0
    text = capsys.readouterr().out
    assert "T_f = " in text and "active constraint" in text
    assert ("t^5" in text) == (order == 5)
    data = json.loads(out.read_text())
    assert data["schema"] == "cl-planner/plan-result" and data["version"] == 3
    res = data["result"]
    assert res["feasible"] is True
    assert 1.0 <= res["t_f"] <= 3.0
    assert all(m["margin"] >= 0 for m in res["margins"])
    assert data["inputs"]["components"] == ["x", "y", "rz"]
    assert len(data["result"]["coefficients"]["x"]) == order + 1
    series = data["series"]
    n = len(series["t"])
    span = res["t_f"] + data["inputs"]["simulation"]["settle_s"]
    assert n == int(np.ceil(round(span * 1000, 9))) + 1
    assert series["t"][-1] >= span
    for key in ("q", "v", "tau", "z", "z_d"):
        assert np.asarray(series[key]).shape[0] == n


def test_json_allows_independent_resimulation(tmp_path):
    """Rebuild the problem from the JSON inputs alone and get the same motion."""
    out = tmp_path / "r.json"
    assert main(["--urdf", str(PLANAR3), "--json", str(out), *QUICK]) == 0
    data = json.loads(out.read_text())
    inp = data["inputs"]
    robot = RobotModel.from_urdf(inp["urdf"], frame=inp["frame"])
    q0 = robot.q_from_dofs(inp["q0"])
    task = TaskSpace.create(inp["components"], robot.frame_pose(q0).rotation)
    goal = pin.SE3(np.array(inp["goal"]["rotation"]), np.array(inp["goal"]["position"]))
    c = inp["controller"]
    problem = PlanningProblem(
        robot, task, Gains.create(c["kp"], c["kd"], task.dim, c["null_damping"]), q0, goal,
        order=inp["order"],
        settings=SimulationSettings(rate=c["rate_hz"], substeps=inp["simulation"]["substeps"],
                                    settle=inp["simulation"]["settle_s"],
                                    integrator=inp["simulation"]["integrator"]),
    )
    ro = problem.rollout(data["result"]["t_f"], record=True)
    np.testing.assert_allclose(ro.q, data["series"]["q"], atol=1e-9)
    np.testing.assert_allclose(ro.tau, data["series"]["tau"], atol=1e-7)


def test_help_documents_units(capsys):
    with pytest.raises(SystemExit) as exc:
        get_argument_parser().parse_args(["--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for fragment in ("[s]", "[Hz]", "[N/m", "[rad or m]", "--order", "Exit codes"):
        assert fragment in text


def test_defaults_reproduce_the_paper_task(planar3):
    """The planar3 defaults start at q0 = (pi/6, pi/12, pi/12), whose forward kinematics is
    the paper's printed start, and head for the paper's goal."""
    spec = spec_config.merge(spec_config.load_toml(spec_config.task_file("planar3")),
                        {"robot.urdf": str(PLANAR3)})
    plan = config.build(spec)
    z0 = plan.problem.task.coordinates(plan.problem.start)[[0, 1, 5]]
    np.testing.assert_allclose(z0, [1.7317, 1.5853, 1.0472], atol=1e-4)
    zf = plan.problem.task.coordinates(plan.problem.goal)[[0, 1, 5]]
    np.testing.assert_allclose(zf, [-1.2, 0.78, 2.618], atol=1e-9)
    np.testing.assert_allclose(planar3.frame_pose(planar3.q_from_dofs(plan.goal_q_dofs))
                               .translation[:2], [-1.2, 0.78], atol=1e-6)


def test_closed_stdout_does_not_lose_the_json(tmp_path):
    """`plan ... | head -1`: the reader goes away, the result file is still written."""
    import subprocess
    import sys

    out = tmp_path / "r.json"
    cmd = [sys.executable, "-m", "planner", "--urdf", str(PLANAR3), "--json", str(out),
           "--workers", "1", *QUICK]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # gone before the summary is printed: the print gets EPIPE
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert json.loads(out.read_text())["result"]["feasible"] is True


@pytest.mark.parametrize("axis", ["0 0 1", "0 1 0"], ids=["horizontal", "under gravity"])
def test_single_joint_arm_plans(urdf_factory, axis, capsys):
    """nv = 1: Pinocchio hands back flat arrays from its batch calls; the plan still works,
    with and without gravity torque."""
    path = urdf_factory([{"axis": axis, "limit": {"lower": -2, "upper": 2, "velocity": 3,
                                                   "effort": 20}}])
    comp = "rz" if axis == "0 0 1" else "ry"
    code = main(["--urdf", str(path), "--q0", "0", "--goal", "1.0", "--components", comp,
                 "--kp", "50", "--kd", "5", "--workers", "1", *QUICK])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "robot test_arm (1 DOF)" in out.out


@pytest.mark.parametrize("given, threads", [(None, 1), ("2", min(2, os.cpu_count() or 1))])
def test_plan_runs_numpy_blas_on_one_thread_unless_told_otherwise(given, threads):
    """OpenBLAS starts min(OPENBLAS_NUM_THREADS, cores) - 1 threads when NumPy loads."""
    env = {k: v for k, v in subprocess_env().items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    code = ("import planner.cli.plan, os; import numpy; "
            "print(os.environ['OPENBLAS_NUM_THREADS'], len(os.listdir('/proc/self/task')))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == [given or "1", str(threads)]


def test_the_process_command_line_freezes_the_objects_left_for_a_fast_exit():
    """main() on the process's own argv ends with gc.freeze() (the collections at exit
    would walk every object of the imports); main([...]) called by a program does not."""
    import gc

    before = gc.get_freeze_count()
    assert main(["--robot", "planar3", "--t-max", "oops"]) != 0
    assert gc.get_freeze_count() == before
    code = (
        "import gc, sys\n"
        "from planner.cli.plan import main\n"
        "sys.argv = ['plan', '--robot', 'planar3', '--t-max', 'oops']\n"
        "code = main()\n"
        "print(code, gc.get_freeze_count())\n"
    )
    out = python_output(code)
    assert out[0] != "0" and int(out[1]) > 1000
