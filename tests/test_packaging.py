"""The built wheel works outside the checkout: ``plan --robot planar3`` from a fresh venv.

The wheel is built from a copy of the source tree with ``PLANNER_NO_KERNEL=1`` (pure
Python: the compiled kernel is not built a second time) and installed into a new virtual
environment. The new environment finds the dependencies (Pinocchio, pymoo, ...) in this
interpreter's site-packages through a ``.pth`` line, so nothing is downloaded and the
checkout's editable install is not active there; ``planner`` and the console scripts
come from the wheel alone. The commands run from an empty folder.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.slow

# Not part of a clean clone: local environments, build output, caches, compiled kernels.
_NOT_SOURCE = shutil.ignore_patterns(
    ".git", ".venv", "venv", "build", "dist", "out", "__pycache__", ".pytest_cache",
    ".ruff_cache", ".hypothesis", "*.egg-info", "*.so",
)


def _dependency_dirs() -> list[str]:
    """This environment's import folders (site-packages, and the cmeel prefix that
    Pinocchio's own .pth file adds), without the checkout itself."""
    prefix, root = Path(sys.prefix).resolve(), ROOT.resolve()
    dirs = [Path(p).resolve() for p in sys.path if p and Path(p).is_dir()]
    return list(dict.fromkeys(str(d) for d in dirs if d != root and d.is_relative_to(prefix)))


def _run(cmd: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{' '.join(cmd)} exited {done.returncode}:\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, dict[str, str], Path]:
    """(bin folder of the fresh venv, its environment variables, the wheel)."""
    tmp = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("PLANNER_") and k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=_NOT_SOURCE)
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--wheel-dir", str(tmp / "dist"),
          str(src)], tmp, {**env, "PLANNER_NO_KERNEL": "1"})
    (wheel,) = (tmp / "dist").glob("cl_planner-*.whl")

    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp, env)
    python = venv / "bin" / "python"
    site = _run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                tmp, env).stdout.strip()
    Path(site, "_cl_planner_test_deps.pth").write_text("\n".join(_dependency_dirs()) + "\n")
    # Offline: every dependency the wheel declares must already be there.
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-index",
          str(wheel)], tmp, env)
    _run([sys.executable, "-m", "pip", "--python", str(python), "check"], tmp, env)
    return venv / "bin", env, wheel


def test_the_wheel_ships_the_urdf_and_the_task_files(installed):
    _, _, wheel = installed
    with zipfile.ZipFile(wheel) as whl:
        names = set(whl.namelist())
        shipped = whl.read("planner/data/planar3.urdf")
        entry_points = whl.read(next(n for n in names if n.endswith("entry_points.txt")))
    assert shipped == (ROOT / "urdf" / "planar3.urdf").read_bytes()
    tasks = {p.name for p in (ROOT / "planner" / "tasks").glob("*.toml")}
    assert {f"planner/tasks/{t}" for t in tasks} <= names
    assert not any(n.endswith(".so") for n in names)
    scripts = entry_points.decode().split("[console_scripts]")[1].split()
    assert "plan-compare" in scripts and "compare" not in scripts


def test_plan_planar3_runs_from_another_folder(installed, tmp_path):
    bin_dir, env, _ = installed
    where = _run([str(bin_dir / "python"), "-c", "import planner; print(planner.__file__)"],
                 tmp_path, env).stdout
    assert Path(where.strip()).is_relative_to(bin_dir.parent)
    done = _run([str(bin_dir / "plan"), "--robot", "planar3", "--quiet"], tmp_path, env)
    assert any(line.startswith("T_f = ") and "feasible" in line
               for line in done.stdout.splitlines()), done.stdout
    helped = _run([str(bin_dir / "plan-compare"), "--help"], tmp_path, env)
    assert helped.stdout.startswith("usage: plan-compare")
