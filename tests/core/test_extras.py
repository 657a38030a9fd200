"""Optional extras (issue 21, item 7): the core plans without dask, meshcat or pycollada,
and a feature that needs a missing one fails with one line naming the extra (exit 2).

A missing package is simulated in a fresh interpreter by ``sys.modules[name] = None``,
which makes ``import name`` raise ImportError.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import tomllib

from planner.core.extras import NEEDS
from tests.conftest import ROOT

OPTIONAL = ("meshcat", "collada", "dask", "distributed")
TINY = ["--population", "6", "--elites", "1", "--generations", "1"]


def _run(code: str, blocked=OPTIONAL) -> subprocess.CompletedProcess:
    prelude = "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in blocked)
    return subprocess.run([sys.executable, "-c", prelude + code], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


def _requirement_names(requirements: list[str]) -> set[str]:
    return {re.split(r"[\[<>=!~; ]", r, maxsplit=1)[0].lower() for r in requirements}


def test_the_core_dependencies_leave_the_optional_parts_out():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = _requirement_names(project["dependencies"])
    assert not core & {"meshcat", "pycollada", "dask"}
    extras = project["optional-dependencies"]
    assert _requirement_names(extras["html"]) == {"meshcat", "pycollada"}
    assert extras["dask"] == [r for r in extras["dask"] if r.startswith("dask[distributed]")]
    assert extras["all"] == ["cl-planner[html,dask,ros,mujoco]"]
    assert _requirement_names(extras["ros"]) == {"rosbags"}
    assert _requirement_names(extras["mujoco"]) == {"mujoco"}
    # The README's `pip install -e ".[test]"` installs every optional part the tests use.
    assert "cl-planner[all]" in extras["test"]
    assert '".[test]"' in (ROOT / "README.md").read_text()


def test_plan_without_the_optional_packages(tmp_path):
    out = tmp_path / "r.json"
    code = ("from planner.cli.plan import main\n"
            f"code = main(['--robot', 'planar3', '--json', {str(out)!r}, '--quiet', *{TINY!r}])\n"
            f"bad = [m for m in {OPTIONAL!r} if sys.modules.get(m) is not None]\n"
            "print('exit', code, bad)\n")
    done = _run(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "exit 0 []"
    assert json.loads(out.read_text())["result"]["t_f"] > 0


def test_the_api_plans_without_the_optional_packages():
    done = _run("import planner\n"
                "r = planner.plan('planar3', population=6, elites=1, generations=1)\n"
                "print(r.t_f > 0)\n")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True"]


def test_html_without_meshcat_names_the_extra(tmp_path):
    page = tmp_path / "p.html"
    done = _run("from planner.cli.plan import main\n"
                f"sys.exit(main(['--robot', 'planar3', '--html', {str(page)!r}, *{TINY!r}]))\n",
                blocked=("meshcat",))
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "plan: error: --html needs meshcat: pip install 'cl-planner[html]'"
    ]
    assert not page.exists()


def test_the_api_export_without_meshcat_names_the_extra(tmp_path):
    done = _run("import planner\n"
                "from planner.output.html import export_html\n"
                "r = planner.plan('planar3', population=6, elites=1, generations=1)\n"
                "try:\n"
                f"    export_html(r, {str(tmp_path / 'p.html')!r})\n"
                "except planner.ConfigError as exc:\n"
                "    print(exc)\n", blocked=("meshcat",))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "html needs meshcat: pip install 'cl-planner[html]'"


def test_scheduler_without_dask_names_the_extra(tmp_path):
    done = _run("from planner.cli.compare import main\n"
                f"sys.exit(main(['--robots', 'planar3', '--out', {str(tmp_path)!r}, "
                "'--scheduler', 'tcp://127.0.0.1:1']))\n")
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines()[-1].endswith(
        "error: --scheduler needs dask: pip install 'cl-planner[dask]'")


def test_pareto_scheduler_without_dask_names_the_extra():
    done = _run("from planner.cli.plan import main\n"
                "sys.exit(main(['--robot', 'planar3', '--pareto', 'time,energy', "
                "'--scheduler', 'tcp://127.0.0.1:1', *" + repr(TINY) + "]))\n")
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        "plan: error: --scheduler needs dask: pip install 'cl-planner[dask]'"
    ]


def test_every_feature_names_an_extra_of_pyproject():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    for _module, package, extra in NEEDS.values():
        assert package in " ".join(extras[extra])
