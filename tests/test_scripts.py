"""Every script under scripts/ starts: its imports resolve and ``--help`` exits 0 (a stale
import in scripts/bench.py went unnoticed through a restructuring)."""

import subprocess
import sys

import pytest

from tests.conftest import ROOT, subprocess_env

SCRIPTS = sorted((ROOT / "scripts").glob("*.py"))


def test_there_are_scripts():
    assert len(SCRIPTS) >= 5


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_script_help(script):
    done = subprocess.run([sys.executable, str(script), "--help"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, env=subprocess_env())
    assert done.returncode == 0, done.stderr
    assert "usage:" in done.stdout
