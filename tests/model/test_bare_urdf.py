"""plan --urdf planar3.urdf (the design's command) from a folder without that file: one
line offering the packaged URDF and --robot planar3, exit 2; other names unchanged."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import ROOT, subprocess_env


def plan(cwd, *argv):
    return subprocess.run([sys.executable, "-m", "planner", *argv], cwd=cwd,
                          capture_output=True, text=True, env=subprocess_env())


def test_the_design_command_from_the_checkout_offers_both_ways():
    done = plan(ROOT, "--urdf", "planar3.urdf", "--order", "5")
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == ("plan: error: cannot load URDF 'planar3.urdf': no such file "
                           "here; the package has it: give --urdf urdf/planar3.urdf or "
                           "--robot planar3\n")


def test_an_example_urdf_by_bare_name(tmp_path):
    done = plan(ROOT, "--urdf", "scara4.urdf")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1
    assert "give --urdf urdf/examples/scara4.urdf" in done.stderr
    assert "--robot" not in done.stderr  # no robot of that name


def test_from_elsewhere_the_path_is_absolute(tmp_path):
    done = plan(tmp_path, "--urdf", "planar3.urdf")
    assert done.returncode == 2
    assert f"give --urdf {ROOT / 'urdf' / 'planar3.urdf'} or --robot planar3" in done.stderr


@pytest.mark.parametrize("name", ["nothere.urdf", "sub/planar3.urdf"])
def test_other_missing_files_keep_the_plain_message(tmp_path, name):
    done = plan(tmp_path, "--urdf", name)
    assert done.returncode == 2
    assert done.stderr == f"plan: error: cannot load URDF '{name}': no such file; check the path\n"
