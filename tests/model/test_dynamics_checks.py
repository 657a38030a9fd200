"""Arms without usable dynamics (issue 22, item 3): every massless joint and every missing
limit in one message, "no mass" told apart from "no inertia", and the opt-in estimate of
mass and inertia from the collision geometry, checked against the solids' formulas."""

import json
from pathlib import Path

import numpy as np
import pytest

from planner.cli.plan import main
from planner.core.exceptions import EXIT_BAD_INPUT, URDFError
from planner.model.robot import RobotModel

BOX = (0.5, 0.06, 0.06)  # [m] link l1's collision box, centred 0.25 m along x
CYLINDER = (0.03, 0.4)  # [m] link l2's collision cylinder: radius, length (along z)
DENSITY = 2700.0  # [kg/m^3]


def _urdf(tmp_path, effort: bool = True, l2_inertial: str = "") -> str:
    lim = 'effort="20" ' if effort else ""
    text = f"""<robot name="kin2">
  <link name="base"/>
  <link name="l1"><collision><origin xyz="0.25 0 0"/>
    <geometry><box size="{BOX[0]} {BOX[1]} {BOX[2]}"/></geometry></collision></link>
  <link name="l2">{l2_inertial}<collision><origin xyz="0.2 0 0"/>
    <geometry><cylinder radius="{CYLINDER[0]}" length="{CYLINDER[1]}"/></geometry></collision>
  </link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2" {lim}/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" {lim}/>
  </joint>
  <joint name="jt" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.4 0 0"/>
  </joint>
</robot>"""
    path = tmp_path / "kin2.urdf"
    path.write_text(text)
    return str(path)


def _error_line(capsys, *argv) -> str:
    assert main([*argv, "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_kinematics_only_and_missing_limits_in_one_message(capsys, tmp_path):
    line = _error_line(capsys, "--urdf", _urdf(tmp_path, effort=False),
                       "--q0", "0.2", "0.5", "--goal-q", "1.0", "1.2")
    assert "no link has mass" in line
    assert "joint 'j1' moves no mass" in line and "joint 'j2' moves no mass" in line
    assert "effort limit is missing" in line and "--limit j1.effort=VALUE" in line
    assert "--inertia-from-geometry DENSITY" in line


def test_zero_inertia_is_not_called_no_mass(tmp_path):
    point = ('<inertial><origin xyz="0 0 0"/><mass value="1.5"/>'
             '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>')
    with pytest.raises(URDFError) as info:
        RobotModel.from_urdf(_urdf(tmp_path, l2_inertial=point))
    message = str(info.value)
    assert "joint 'j2' moves 1.5 kg but no inertia about its axis" in message
    assert "joint 'j1' moves no mass" not in message  # j1 carries l2's 1.5 kg at 0.5 m


def test_a_missing_limit_alone_keeps_its_own_message(capsys, tmp_path):
    mass = ('<inertial><origin xyz="0.2 0 0"/><mass value="1"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>')
    text = Path(_urdf(tmp_path, effort=False, l2_inertial=mass)).read_text()
    text = text.replace('<link name="l1">', f'<link name="l1">{mass}')
    path = tmp_path / "massive.urdf"
    path.write_text(text)
    line = _error_line(capsys, "--urdf", str(path), "--q0", "0.2", "0.5",
                       "--goal-q", "1.0", "1.2")
    assert "effort limit is missing" in line and "mass" not in line


def test_the_estimate_is_the_solid_inertia_of_the_geometry(tmp_path):
    robot = RobotModel.from_urdf(_urdf(tmp_path), inertia_from_geometry=DENSITY)
    assert robot.estimated_inertia == ("l1", "l2")
    model = robot.full_model
    box = model.inertias[model.getJointId("j1")]
    a, b, c = BOX
    m = DENSITY * a * b * c
    assert box.mass == pytest.approx(m, rel=1e-9)
    np.testing.assert_allclose(box.lever, [0.25, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.diag(box.inertia),
                               [m * (b * b + c * c) / 12, m * (a * a + c * c) / 12,
                                m * (a * a + b * b) / 12], rtol=1e-9)
    cyl = model.inertias[model.getJointId("j2")]
    r, h = CYLINDER
    m = DENSITY * np.pi * r * r * h
    assert cyl.mass == pytest.approx(m, rel=1e-9)
    np.testing.assert_allclose(np.diag(cyl.inertia),
                               [m * (3 * r * r + h * h) / 12] * 2 + [m * r * r / 2], rtol=1e-6)


def test_a_plan_on_estimated_inertia_is_warned_and_recorded(capsys, tmp_path):
    out = tmp_path / "r.json"
    code = main(["--urdf", _urdf(tmp_path), "--q0", "0.2", "0.5", "--goal-q", "1.0", "1.2",
                 "--inertia-from-geometry", "2700", "--population", "4", "--generations", "1",
                 "--elites", "1", "--quiet", "--json", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "warning: the mass and inertia of 2 links (l1, l2) are estimated" in text
    recorded = json.loads(out.read_text())["inputs"]["estimated_inertia"]
    assert recorded == {"links": ["l1", "l2"], "density": 2700.0}


@pytest.mark.parametrize("density", ["0", "-5", "nan"])
def test_a_density_must_be_positive(capsys, tmp_path, density):
    line = _error_line(capsys, "--urdf", _urdf(tmp_path), "--q0", "0.2", "0.5",
                       "--goal-q", "1.0", "1.2", f"--inertia-from-geometry={density}")
    assert "--inertia-from-geometry" in line and "density" in line
