"""The scripts of examples/ run and print what they promise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(name: str, *args: str, cwd: Path) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=cwd, capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.py")))
def test_examples_are_short(name):
    assert len((EXAMPLES / name).read_text().splitlines()) <= 30


def test_ur5_from_model(tmp_path):
    out = run("ur5_from_model.py", cwd=tmp_path)
    assert "T_f = 0." in out and "active: " in out


def test_planar3_torques(tmp_path):
    out = run("planar3_torques.py", str(tmp_path / "tau.png"), cwd=tmp_path)
    assert "T_f = 1.5" in out
    assert (tmp_path / "tau.png").stat().st_size > 10_000


def test_goal_sweep(tmp_path):
    out = run("goal_sweep.py", cwd=tmp_path)
    lines = out.strip().splitlines()
    assert len(lines) == 5 and "joint1 effort" in lines[1]
