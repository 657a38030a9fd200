"""scripts/reference_calibration.py: the plant variants have the stated inertias, the
readings are judged by the stated bands, and the script runs."""

import importlib.util
import subprocess
import sys

import numpy as np
import pytest

from planner.model.robot import RobotModel
from tests.conftest import ROOT, subprocess_env

SCRIPT = ROOT / "scripts" / "reference_calibration.py"
TABLE1 = [(1.5, 1.0), (1.2, 0.8), (1.0, 0.6)]  # (mass [kg], length [m]) of the paper


def _module():
    spec = importlib.util.spec_from_file_location("reference_calibration", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def rc():
    return _module()


@pytest.mark.parametrize("kind, at, about_com", [
    ("rod", 0.5, lambda m, L: m * L**2 / 12),   # uniform rod: centre at L / 2
    ("mid", 0.5, lambda m, L: 0.0),             # point mass at mid-link
    ("end", 1.0, lambda m, L: 0.0),             # point mass at the far end
])
def test_variant_inertias_against_pinocchio(rc, tmp_path, kind, at, about_com):
    """Pinocchio's inertia of the built model: mass, centre of mass, and the moment about
    the joint axis m c^2 + I_c (rod m L^2 / 3, mid m L^2 / 4, end m L^2)."""
    path = tmp_path / f"{kind}.urdf"
    path.write_text(rc.variant_urdf(kind))
    robot = RobotModel.from_urdf(path, frame="tip")
    about_joint = {"rod": 1 / 3, "mid": 1 / 4, "end": 1.0}[kind]
    for j, (m, L) in enumerate(TABLE1, start=1):
        inertia = robot.model.inertias[j]
        assert inertia.mass == pytest.approx(m)
        np.testing.assert_allclose(inertia.lever, [at * L, 0.0, 0.0], atol=1e-12)
        assert inertia.inertia[2, 2] == pytest.approx(about_com(m, L), abs=1e-12)
        # the spatial inertia at the joint frame: angular zz block = moment about the axis
        assert inertia.matrix()[5, 5] == pytest.approx(about_joint * m * L**2, rel=1e-9)


def test_variant_rejects_an_unknown_kind(rc):
    with pytest.raises(ValueError, match="inertia 'shell'"):
        rc.variant_urdf("shell")


def test_meets_uses_the_three_bands(rc):
    """1 % on each T_f, 0.5 points on the overshoot; just outside any band fails."""
    def m(r3, r5, over):
        return {"residual": {3: r3, 5: r5}, "overshoot": {"component": over}}

    assert rc.meets(m(0.0099, -0.0099, 0.0256 + 0.0049), "component")
    assert not rc.meets(m(0.0101, 0.0, 0.0256), "component")
    assert not rc.meets(m(0.0, -0.0101, 0.0256), "component")
    assert not rc.meets(m(0.0, 0.0, 0.0256 - 0.0051), "component")
    assert rc.cost(m(0.01, 0.0, 0.0256), "component") == pytest.approx(1.0)
    assert rc.cost(m(0.0, 0.0, 0.0206), "component") == pytest.approx(1.0)


def test_one_plant_measurement_reproduces_the_paper_configuration(rc, tmp_path):
    """The rod, held-torque plant with the gains of configs/planar3-paper.toml gives the
    T_f that docs/reference-case.md documents for them (+1.63 % / -1.15 %, within the
    scan's resolution) and the per-component overshoot of the cubic (2.18 %)."""
    args = rc.parse_args(["--resolution", "1e-4"])
    plant = rc.Plant("rod", "hold", tmp_path, args)
    m = plant.measure([360.0, 44.0, 5000.0, 1.7])
    assert m["t_f"][3] == pytest.approx(1.311875, abs=2e-4)
    assert m["t_f"][5] == pytest.approx(1.591641, abs=2e-4)
    assert m["overshoot"]["component"] == pytest.approx(0.0218, abs=5e-4)


def test_help():
    done = subprocess.run([sys.executable, str(SCRIPT), "--help"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, env=subprocess_env())
    assert done.returncode == 0, done.stderr
    assert "--inertias" in done.stdout and "--torques" in done.stdout
