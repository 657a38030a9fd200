"""Joints and links that share names (as the Kinova Gen3 lite's do) never cause an internal
error: locking, reduction, frame lookup, the JSON, the figures and the HTML page (#22)."""

import json

import pytest

from planner.cli.plan import main

LINK = ('<link name="{n}"><inertial><origin xyz="{x} 0 0"/><mass value="{m}"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')
JOINT = ('<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{n}"/>'
         '<origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>'
         '<limit lower="-3" upper="3" velocity="2" effort="20"/></joint>')


@pytest.fixture()
def clash_urdf(tmp_path):
    links = [LINK.format(n=n, x=x, m=m) for n, x, m in (("J1", 0.2, 1), ("J2", 0.15, 0.8),
                                                        ("J3", 0.1, 0.5))]
    joints = [JOINT.format(n=n, p=p, x=x) for n, p, x in (("J1", "base", 0), ("J2", "J1", 0.4),
                                                          ("J3", "J2", 0.3))]
    text = ('<robot name="clash"><link name="base"/>' + "".join(links + joints)
            + '<link name="END_EFFECTOR"/><joint name="END_EFFECTOR" type="fixed">'
            '<parent link="J3"/><child link="END_EFFECTOR"/><origin xyz="0.2 0 0"/></joint>'
            "</robot>")
    path = tmp_path / "clash.urdf"
    path.write_text(text)
    return str(path)


THREE = ["--q0", "0.2", "0.5", "0.1", "--goal-q", "1.0", "1.2", "0.4"]
TWO = ["--q0", "0.2", "0.5", "--goal-q", "1.0", "1.2"]


@pytest.mark.parametrize("extra", [
    THREE,
    ["--lock", "J3=0", *TWO],
    ["--frame", "J2", *TWO],
    ["--frame", "END_EFFECTOR", *THREE],
    ["--lock", "J3=0", "--frame", "END_EFFECTOR", *TWO, "--html", "{out}/p.html",
     "--plots", "{out}/figs"],
])
def test_shared_names_plan_and_export(capsys, tmp_path, clash_urdf, extra):
    argv = [a.format(out=tmp_path) for a in extra]
    code = main(["--urdf", clash_urdf, *argv, "--json", str(tmp_path / "r.json"),
                 "--population", "4", "--generations", "1", "--elites", "1", "--quiet"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "internal error" not in err
    result = json.loads((tmp_path / "r.json").read_text())
    assert result["inputs"]["robot"] == "clash"
