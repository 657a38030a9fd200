"""`plan-compare`: the suite on a small subset (planar3 and ur5, quintic, small GA)."""

from __future__ import annotations

import csv
import io
import math
import pickle

import pytest

from planner.cli.compare import get_argument_parser, jobs_from_args, main
from planner.model.registry import robot_layer
from planner.output.suite import CSV_COLUMNS, FILE_NAMES, Row, csv_text, markdown_table
from planner.spec import config as spec_config
from planner.spec.defaults import DEFAULTS
from planner.suite import Job, make_jobs, run_job, run_suite

SMALL = ["--population", "6", "--generations", "3", "--seed", "3"]
SUBSET = ["--robots", "planar3,ur5", "--orders", "5", *SMALL]


@pytest.fixture(scope="module")
def subset_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    code = main([*SUBSET, "--out", str(out), "--quiet"])
    return code, out


def _csv_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_subset_writes_table_csv_and_chart(subset_run):
    code, out = subset_run
    assert code == 0
    rows = _csv_rows(out / FILE_NAMES["csv"])
    assert [r["robot"] for r in rows] == ["planar3", "ur5"]
    assert list(rows[0]) == list(CSV_COLUMNS)
    md = (out / FILE_NAMES["markdown"]).read_text()
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert len(table) == 1 + len(rows)  # header + one line per row
    for row, line in zip(rows, table[1:], strict=True):
        assert line.startswith(f"| {row['robot']} | {row['dof']} | quintic | ")
        assert f"{float(row['t_f']):.4f}" in line and line.endswith("| planned |")
    png = (out / FILE_NAMES["chart"]).read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 5000
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_subset_rows_obey_physics_and_the_limits(subset_run):
    _, out = subset_run
    for row in _csv_rows(out / FILE_NAMES["csv"]):
        task = spec_config.load_toml(spec_config.task_file(row["robot"]))
        t_min = task.get("search.t_min", DEFAULTS["search.t_min"])
        t_max = task.get("search.t_max", DEFAULTS["search.t_max"])
        t_f = float(row["t_f"])
        assert row["status"] == "planned"
        assert t_min <= t_f <= t_max
        # the recorded motion keeps every limit and arrives
        assert float(row["effort_ratio"]) <= 1.0 + 1e-9
        assert float(row["velocity_ratio"]) <= 1.0 + 1e-9
        assert float(row["position_error"]) <= DEFAULTS["arrival.position"]
        assert float(row["orientation_error"]) <= DEFAULTS["arrival.orientation"]
        # a tracking controller cannot beat the time-optimal timing of the same path with
        # perfect tracking (2 % allowance for TOPP-RA's path discretisation)
        bound = float(row["toppra_bound"])
        assert 0.0 < bound < math.inf
        assert float(row["bound_ratio"]) == pytest.approx(t_f / bound)
        assert t_f >= 0.98 * bound
        # the polynomial with perfect tracking is no faster than the time-optimal timing
        assert float(row["open_loop_bound"]) >= 0.98 * bound


def test_rows_do_not_depend_on_execution_order(subset_run):
    """Run the same jobs last-first through a mapper: identical rows, except wall time."""
    _, out = subset_run
    args = get_argument_parser().parse_args(SUBSET)
    jobs = jobs_from_args(args)
    calls = []

    def reversed_mapper(fn, items):
        items = list(items)
        results = [fn(job) for job in reversed(items)]
        calls.append([job.robot for job in reversed(items)])
        return list(reversed(results))

    rows = run_suite(jobs, reversed_mapper)
    assert calls == [["ur5", "planar3"]]
    first = _csv_rows(out / FILE_NAMES["csv"])
    again = list(csv.DictReader(io.StringIO(csv_text(rows))))
    assert [r["robot"] for r in again] == ["planar3", "ur5"]
    for a, b in zip(first, again, strict=True):
        a.pop("wall_time"), b.pop("wall_time")
        assert a == b


def test_unplannable_robots_are_rows_with_the_reason():
    limits = run_job(Job("double_pendulum", 5))
    assert limits.status == "skipped" and limits.t_f is None
    assert "joint1" in limits.reason and "limit" in limits.reason
    assert limits.error in ("MissingLimit", "ConfigError")
    floating = run_job(Job("talos", 3))
    assert floating.status == "skipped" and floating.error == "FloatingBaseError"
    assert "floating" in floating.reason
    table = markdown_table([limits, floating])
    assert "| double_pendulum | n/a | quintic | jtpd | n/a |" in table
    assert "skipped: robot 'talos' has a floating (free-flyer) base" in table


def test_a_robot_without_a_default_task_is_skipped_with_its_dof():
    row = run_job(Job("ur3", 5))
    assert row.status == "skipped" and row.dof == 6
    assert "--task FILE" in row.reason and 'name = "ur3"' in row.reason
    assert "planner/tasks" not in row.reason  # not a file inside the installed package


def test_gains_that_diverge_fail_the_row_not_the_run():
    row = run_job(Job("ur5", 5, (("controller.kd", 1e5),), bounds=False))
    assert row.status == "failed" and row.error == "UnstableGains"
    assert row.dof == 6 and row.t_f is None


def test_infeasible_interval_gives_the_closest_motion():
    overrides = {"search.t_min": 0.1, "search.t_max": 0.3, "search.population": 4,
                 "search.generations": 1, "search.elites": 1}
    (row,) = run_suite(make_jobs(["ur5"], [5], overrides, bounds=False))
    assert row.status == "infeasible" and row.error == "NoFeasiblePlan"
    assert 0.1 <= row.t_f <= 0.3
    assert max(row.velocity_ratio, row.effort_ratio) > 1.0
    assert "| ur5 | 6 | quintic |" in markdown_table([row])


def test_jobs_and_rows_pickle():
    job = make_jobs(["ur5"], [3], {"search.seed": 2})[0]
    assert pickle.loads(pickle.dumps(job)) == job
    assert pickle.loads(pickle.dumps(run_job)) is run_job
    row = Row("ur5", 3, "skipped", reason="x | y")
    assert pickle.loads(pickle.dumps(row)) == row
    assert "x \\| y" in markdown_table([row])


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--robots", "ur5,ur6"], "unknown robot in --robots 'ur6'"),
        (["--orders", "4"], "unsupported order '4'"),
        (["--population", "1"], "population 1 must be at least 2"),
        (["--robots", ""], "--robots needs at least one value"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    out = tmp_path / "o"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_output_folder_must_be_creatable(tmp_path, capsys):
    assert main(["--robots", "ur5", "--out", str(tmp_path / "a" / "b")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_default_suite_covers_the_issue_robots():
    args = get_argument_parser().parse_args([])
    jobs = jobs_from_args(args)
    robots = {j.robot for j in jobs}
    assert {"planar3", "ur5", "ur10", "panda", "kinova", "xarm7", "z1", "talos_arm",
            "double_pendulum", "talos"} <= robots
    assert {j.order for j in jobs} == {3, 5}
    assert all(dict(j.overrides)["search.elites"] < dict(j.overrides)["search.population"]
               for j in jobs)
    assert robot_layer("talos_arm")["robot.name"] == "talos_arm"


def test_user_tasks_and_suite_files_become_rows(tmp_path, urdf_factory):
    urdf = urdf_factory([{"axis": "0 0 1"}, {"axis": "0 0 1"}], name="my_arm")
    (tmp_path / "tasks").mkdir()
    task = tmp_path / "tasks" / "mine.toml"
    task.write_text(f"[robot]\nname = \"mine\"\nurdf = \"{urdf}\"\n[task]\nq0 = [0.3, 0.8]\n"
                    "goal_q = [1.0, 0.4]\n[search]\nt_min = 0.05\nt_max = 3.0\n")
    suite = tmp_path / "suite.toml"
    suite.write_text('robots = ["planar3"]\ntasks = ["tasks/mine.toml"]\n')
    out = tmp_path / "out"
    assert main(["--suite", str(suite), "--orders", "5", "--no-bounds", "--out", str(out),
                 *SMALL, "--quiet"]) == 0
    rows = {r["robot"]: r for r in _csv_rows(out / FILE_NAMES["csv"])}
    assert set(rows) == {"planar3", "mine"}
    assert rows["mine"]["status"] == "planned" and rows["mine"]["dof"] == "2"
    jobs = jobs_from_args(get_argument_parser().parse_args(["--task", str(task)]))
    assert [(j.robot, j.order, j.task) for j in jobs] == [("mine", 3, str(task)),
                                                          ("mine", 5, str(task))]


def test_a_task_file_without_a_robot_is_an_input_error(tmp_path, capsys):
    task = tmp_path / "bad.toml"
    task.write_text("[task]\nq0 = [0.0]\n")
    assert main(["--task", str(task), "--out", str(tmp_path)]) == 2
    assert "names no robot" in capsys.readouterr().err
