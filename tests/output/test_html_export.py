"""The standalone meshcat page: its scene follows the simulated motion, it renders in
headless Chromium from file:// without network, and the robot is visible and moves."""

from __future__ import annotations

import base64
import colorsys
import json
import logging
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from planner import build as config
from planner.core.exceptions import ConfigError
from planner.model.registry import resolve_robot
from planner.model.robot import RobotModel
from planner.output import geometry
from planner.output import html as page
from planner.run import solve
from tests.conftest import PLANAR3, QUICK_SEARCH, planar3_spec

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="headless chromium is not installed (apt-get install chromium; .ci/run does)",
)
SIZE = (800, 600)
# URDF colours of planar3's three links (urdf/planar3.urdf).
LINK_RGB = {"link1": (0.95, 0.45, 0.10), "link2": (0.15, 0.45, 0.85), "link3": (0.20, 0.70, 0.30)}


@pytest.fixture(scope="module")
def result():
    return solve(config.build(planar3_spec(**QUICK_SEARCH)))


@pytest.fixture(scope="module")
def planar3_page(result, tmp_path_factory) -> Path:
    return page.export_html(result, tmp_path_factory.mktemp("html") / "planar3.html")


@pytest.fixture(scope="module")
def start_shot(planar3_page) -> np.ndarray:
    """Canvas pixels of the planar3 page frozen at t = 0."""
    return _canvas(screenshot(planar3_page, "#t=0", planar3_page.with_name("t0.png")))


def scene_commands(html: str) -> list[dict]:
    """The meshcat commands embedded in a page, decoded."""
    block = re.search(r"var scene = \[(.*?)\];", html, re.S).group(1)
    texts = re.findall(r'"([A-Za-z0-9+/=]+)"', block)
    return [umsgpack.unpackb(base64.b64decode(s)) for s in texts]


def _animation(commands: list[dict]) -> dict:
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    return anim


def _track(clip: dict, name: str) -> tuple[np.ndarray, np.ndarray]:
    (track,) = [t for t in clip["tracks"] if t["name"] == name]
    keys = track["keys"]
    return np.array([k["time"] for k in keys]), np.array([k["value"] for k in keys])


def _line_points(commands: list[dict], path: str) -> np.ndarray:
    (cmd,) = [c for c in commands if c["type"] == "set_object" and c["path"] == path]
    array = cmd["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    return np.frombuffer(array.data, dtype=np.float32).reshape(-1, 3)


# ------------------------------------------------------------------ scene content


def test_page_is_one_self_contained_file(planar3_page):
    html = planar3_page.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in html  # the JS bundle is inlined
    assert not re.search(r"<script[^>]+src=|<link[\s>]|<img[\s>]|<iframe[\s>]", html)
    assert "fetch(" not in html.split("</script>")[-2]  # the scene needs no request
    assert not list(planar3_page.parent.glob(".*tmp"))  # atomic write left no temp file


def test_animation_follows_the_simulated_motion_not_the_reference(result, planar3_page):
    commands = scene_commands(planar3_page.read_text(encoding="utf-8"))
    anim = _animation(commands)
    assert anim["options"]["play"] is True
    assert anim["options"]["repetitions"] == float("inf")  # loops
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    (tip_path,) = [p for p in clips if p.endswith("_tip_0")]
    clip = clips[tip_path]
    frames, pos = _track(clip, ".position")
    t = frames / clip["fps"]
    ro = result.rollout
    assert t[-1] == pytest.approx(ro.t[-1], abs=1.0 / clip["fps"])
    measured = np.stack([np.interp(t, ro.t, ro.z[:, i]) for i in range(2)], axis=1)
    reference = np.stack([np.interp(t, ro.t, ro.z_d[:, i]) for i in range(2)], axis=1)
    np.testing.assert_allclose(pos[:, :2], measured, atol=1e-4)
    # The closed loop lags its reference by decimetres on this fast motion.
    assert np.max(np.linalg.norm(pos[:, :2] - reference, axis=1)) > 0.05
    # Every link is animated with positions and orientations.
    assert len(clips) == 5
    for c in clips.values():
        _, quat = _track(c, ".quaternion")
        np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-9)


def test_paths_are_the_reference_polynomial_and_the_simulated_tip(result, planar3_page):
    commands = scene_commands(planar3_page.read_text(encoding="utf-8"))
    reference = _line_points(commands, "/meshcat/paths/reference")
    actual = _line_points(commands, "/meshcat/paths/actual")
    problem = result.plan.problem
    np.testing.assert_allclose(reference[0], problem.start.translation, atol=1e-6)
    np.testing.assert_allclose(reference[-1], problem.goal.translation, atol=1e-6)
    robot = problem.robot
    final = robot.frame_pose(robot.q_from_dofs(result.rollout.q[-1])).translation
    np.testing.assert_allclose(actual[-1], final, atol=1e-6)
    np.testing.assert_allclose(actual[0], problem.start.translation, atol=1e-6)
    # The simulated path is not the straight-ish reference: they separate mid-motion.
    gap = np.min(np.linalg.norm(actual[len(actual) // 3][None] - reference, axis=1))
    assert gap > 0.01


def test_camera_is_placed_and_the_scene_centred(planar3_page):
    commands = scene_commands(planar3_page.read_text(encoding="utf-8"))
    (cam,) = [c for c in commands if c["path"] == "/Cameras/default/rotated/<object>"]
    assert cam["property"] == "position"
    (shift,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    offset = np.array(shift["matrix"]).reshape(4, 4).T[:3, 3]
    # planar3 sweeps x in about [-1.3, 1.8] m and y in [-0.1, 1.7] m around its base.
    assert 0.0 < -offset[0] < 0.6 and 0.4 < -offset[1] < 1.2
    assert 1.0 < np.linalg.norm(cam["value"]) < 8.0


def test_unknown_geometry_kind_is_a_config_error(result, tmp_path):
    with pytest.raises(ConfigError, match="visual or collision"):
        page.export_html(result, tmp_path / "x.html", geometry="hull")
    assert not (tmp_path / "x.html").exists()


def _synthetic_motion(robot: RobotModel, T: float = 1.0) -> page.Motion:
    t = np.linspace(0.0, T, 51)
    q0 = robot.neutral_dofs()
    q1 = np.clip(q0 + 0.5, robot.limits.lower, robot.limits.upper)
    q = q0 + (t / T)[:, None] * (q1 - q0)
    data = robot.model.createData()
    ref = []
    for row in q:
        pin.framesForwardKinematics(robot.model, data, robot.q_from_dofs(row))
        ref.append(data.oMf[robot.frame_id].translation.copy())
    return page.Motion(t, q, np.array(ref), f"{robot.name} test motion")


def test_missing_mesh_only_warns(tmp_path, caplog):
    text = PLANAR3.read_text().replace(
        "</robot>",
        '<link name="camera"><visual><geometry><mesh filename="package://nowhere/cam.stl"/>'
        '</geometry></visual></link><joint name="camera_joint" type="fixed">'
        '<parent link="link3"/><child link="camera"/></joint></robot>',
    )
    urdf = tmp_path / "planar3_cam.urdf"
    urdf.write_text(text)
    robot = RobotModel.from_urdf(urdf)  # the planner itself never needs meshes
    with caplog.at_level(logging.WARNING, logger="planner.output.html"):
        html = page.render_page(robot, _synthetic_motion(robot))
    assert "package://nowhere/cam.stl" in caplog.text
    clips = _animation(scene_commands(html))["animations"]
    assert len(clips) == 5  # the four links and the tip are still drawn


def test_a_kind_the_urdf_lacks_falls_back_with_a_warning(caplog):
    robot = RobotModel.from_urdf(PLANAR3)  # visual primitives only, no <collision>
    with caplog.at_level(logging.WARNING, logger="planner.output.html"):
        kind, geom = geometry.choose_geometry(robot, "collision")
    assert kind == "visual" and geom.ngeoms == 5
    assert "no collision elements" in caplog.text
    assert geometry.choose_geometry(robot, None)[0] == "visual"


@pytest.mark.parametrize(
    ("name", "locked"),
    [("ur5", {}), ("panda", {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})],
)
def test_mesh_robots_default_to_the_lean_collision_meshes(name, locked):
    source = resolve_robot(name)
    robot = RobotModel.from_urdf(source.urdf, package_dirs=source.package_dirs, locked=locked)
    kind, geom = geometry.choose_geometry(robot, None)
    assert kind == "collision"
    visual = geometry.load_geometry(robot, "visual")
    assert geometry.mesh_bytes(visual) > geometry.LEAN_MESH_BYTES > geometry.mesh_bytes(geom)
    # The geometry is reduced like the model: every object hangs on an existing joint.
    assert all(o.parentJoint < robot.model.njoints for o in geom.geometryObjects)
    html = page.render_page(robot, _synthetic_motion(robot), None)
    commands = scene_commands(html)
    meshes = [
        c for c in commands
        if c["type"] == "set_object" and c["object"]["geometries"][0]["type"] == "_meshfile"
    ]
    assert {m["object"]["geometries"][0]["format"] for m in meshes} == {"stl"}
    assert len(meshes) >= robot.nv
    assert len(html.encode()) < 2_500_000


# ------------------------------------------------------------------ browser


def screenshot(html: Path, fragment: str, out: Path) -> np.ndarray:
    """RGB pixels of ``html#fragment`` rendered by headless Chromium with no network."""
    from PIL import Image

    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [
                CHROMIUM,
                "--headless",
                "--no-sandbox",
                "--enable-unsafe-swiftshader",
                "--disable-background-networking",
                "--disable-component-update",
                "--no-first-run",
                "--host-resolver-rules=MAP * ~NOTFOUND",
                f"--user-data-dir={profile}",
                f"--window-size={SIZE[0]},{SIZE[1]}",
                f"--screenshot={out}",
                "--virtual-time-budget=3000",
                f"{html.resolve().as_uri()}{fragment}",
            ],
            capture_output=True,
            timeout=180,
            env={**os.environ, "HOME": profile},
        )
    assert out.exists(), proc.stderr.decode(errors="replace")[-2000:]
    return np.asarray(Image.open(out).convert("RGB"), dtype=float) / 255.0


def _hue_mask(img: np.ndarray, rgb: tuple[float, float, float]) -> np.ndarray:
    """Pixels whose hue is within 12 degrees of ``rgb``'s and clearly saturated."""
    from matplotlib.colors import rgb_to_hsv

    hsv = rgb_to_hsv(img)
    h0 = colorsys.rgb_to_hsv(*rgb)[0]
    dh = np.abs((hsv[..., 0] - h0 + 0.5) % 1.0 - 0.5)
    return (dh < 12 / 360) & (hsv[..., 1] > 0.45) & (hsv[..., 2] > 0.2)


VIEW = (SIZE[0], SIZE[1] - page.BAR_PX)  # the 3-D view above the page's control bar


def _canvas(img: np.ndarray) -> np.ndarray:
    return img[30:VIEW[1]]  # without meshcat's "Open Controls" bar and the page's bar


@needs_chromium
@pytest.mark.browser
def test_robot_is_visible_on_a_uniform_background(start_shot):
    img = start_shot
    colours, counts = np.unique((img * 255).round().reshape(-1, 3), axis=0, return_counts=True)
    background = colours[np.argmax(counts)] / 255
    np.testing.assert_allclose(background, page.BACKGROUND, atol=2 / 255)
    assert counts.max() > 0.4 * img.shape[0] * img.shape[1]
    for link, rgb in LINK_RGB.items():
        mask = _hue_mask(img, rgb)
        assert mask.sum() > 150, f"{link} is not visible"
        assert not np.any(np.isclose(img[mask], background, atol=0.05).all(axis=1))
    robot = np.zeros(img.shape[:2], bool)
    for rgb in LINK_RGB.values():
        robot |= _hue_mask(img, rgb)
    rows, cols = np.nonzero(robot)
    # Framed: the arm spans a good part of the view and is not cut by its edges.
    assert cols.max() - cols.min() > 0.2 * img.shape[1]
    assert cols.min() > 5 and cols.max() < img.shape[1] - 5
    assert rows.min() > 5 and rows.max() < img.shape[0] - 5
    magenta = _hue_mask(img, (0.76, 0.09, 0.56))
    assert magenta.sum() > 40  # the reference path and the goal marker


def _project(points: np.ndarray, commands: list[dict]) -> np.ndarray:
    """Pixel (row, column) of world points in [m] seen by the page's camera: a 75 deg
    perspective camera at the commanded position, looking at the (shifted) origin, z up."""
    (cam,) = [c for c in commands if c["path"] == "/Cameras/default/rotated/<object>"]
    (shift,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    offset = np.array(shift["matrix"]).reshape(4, 4).T[:3, 3]
    a, b, c = cam["value"]
    eye = np.array([a, -c, b])  # the camera's parent is turned +90 deg about x
    forward = -eye / np.linalg.norm(eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = points + offset - eye
    depth = d @ forward
    f = 1.0 / np.tan(np.radians(page.FOV_DEG) / 2)
    x_ndc = f * (d @ right) / depth / (VIEW[0] / VIEW[1])
    y_ndc = f * (d @ up) / depth
    return np.stack([(1 - y_ndc) / 2 * VIEW[1], (x_ndc + 1) / 2 * VIEW[0]], axis=1)


def _link1_points(result, t: float) -> np.ndarray:
    """World positions in [m] along link1's axis (0 to 1 m) in the recorded motion at t."""
    robot = result.plan.problem.robot
    k = int(round(t / (result.rollout.t[1] - result.rollout.t[0])))
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.q_from_dofs(result.rollout.q[k]))
    M = data.oMi[robot.model.getJointId("joint1")]
    return np.array([M.act(np.array([s, 0.0, 0.0])) for s in np.linspace(0, 1, 41)])


@needs_chromium
@pytest.mark.browser
def test_robot_moves_later_in_the_animation(result, planar3_page, start_shot, tmp_path):
    """#t=T freezes the recorded pose of time T: link1 is drawn where the camera projects
    its simulated position, at t = 0 and at t = T_f (every orange pixel within a few
    pixels of the projected axis; the drawn link covers most of it)."""
    commands = scene_commands(planar3_page.read_text(encoding="utf-8"))
    t_late = round(result.t_f, 3)
    late = screenshot(planar3_page, f"#t={t_late}", tmp_path / "late.png")
    orange = LINK_RGB["link1"]
    centres = []
    for img, t in ((start_shot, 0.0), (_canvas(late), t_late)):
        mask = _hue_mask(img, orange)
        assert mask.sum() > 100
        seen = np.argwhere(mask) + [30, 0]  # undo the canvas crop
        axis = _project(_link1_points(result, t), commands)
        gap = np.min(np.linalg.norm(seen[:, None] - axis[None], axis=2), axis=1)
        assert np.percentile(gap, 95) < 12, (t, np.percentile(gap, 95))
        covered = np.min(np.linalg.norm(axis[:, None] - seen[None], axis=2), axis=1) < 6
        assert covered.mean() > 0.8, (t, covered.mean())
        centres.append(seen.mean(axis=0))
    assert np.linalg.norm(centres[0] - centres[1]) > 40  # pixels: the arm moved


def _scene_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the robot, the paths and the goal: clearly unlike the background and
    the faint floor grid."""
    bg = np.asarray(page.BACKGROUND)
    grid = np.array([(page.GRID_RGB >> s & 255) / 255 for s in (16, 8, 0)])
    far_bg = np.abs(img - bg).max(axis=2) > 2 * np.abs(grid - bg).max()
    return far_bg


def _span(mask: np.ndarray) -> float:
    """Share of the image width between the 1st and 99th percentile columns of mask."""
    cols = np.nonzero(mask)[1]
    lo, hi = np.percentile(cols, [1, 99])
    return float(hi - lo) / mask.shape[1]


@pytest.fixture(scope="module")
def ur5_result():
    import planner

    return planner.plan("ur5", population=6, generations=2, elites=2)


@needs_chromium
@pytest.mark.browser
def test_ur5_meshes_render_in_their_collada_colours(ur5_result, tmp_path):
    """Default page (collision STL meshes) coloured like the visual Collada files: the
    UR5's steel blue, not Pinocchio's light grey, with clear contrast to the background."""
    path = page.export_html(ur5_result, tmp_path / "ur5.html")
    img = _canvas(screenshot(path, "#t=0.3", tmp_path / "ur5.png"))
    robot = _scene_mask(img)
    assert robot.sum() > 0.1 * robot.size
    blue = _hue_mask(img, (0.31, 0.43, 0.51)) | (
        (img[..., 2] > img[..., 0] + 0.05) & (img.max(axis=2) < 0.7))
    assert blue.sum() > 0.05 * robot.size
    luminance = img @ [0.2126, 0.7152, 0.0722]
    bg = np.asarray(page.BACKGROUND) @ [0.2126, 0.7152, 0.0722]
    assert np.median(bg - luminance[robot]) > 0.35  # dark robot on a near-white page


@needs_chromium
@pytest.mark.browser
@pytest.mark.parametrize("which", ["planar3", "ur5"])
def test_robot_path_and_goal_span_half_the_view(which, result, planar3_page, ur5_result,
                                                tmp_path):
    path = planar3_page if which == "planar3" else page.export_html(
        ur5_result, tmp_path / "ur5.html")
    r = result if which == "planar3" else ur5_result
    for t in (0.0, round(r.t_f, 3)):
        img = _canvas(screenshot(path, f"#t={t}", tmp_path / f"{which}-{t}.png"))
        mask = _scene_mask(img)
        assert _span(mask) > 0.5, (which, t, _span(mask))
        rows, cols = np.nonzero(mask)
        assert cols.min() > 2 and cols.max() < img.shape[1] - 3  # not cut at the sides
    magenta = _hue_mask(img, (0.76, 0.09, 0.56))
    assert magenta.sum() > 300  # the reference tube and the goal marker


def dump_dom(html: Path, fragment: str, budget_ms: int) -> str:
    """The page's DOM after ``budget_ms`` of virtual time in headless Chromium."""
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--enable-unsafe-swiftshader",
             "--disable-background-networking", "--no-first-run",
             "--host-resolver-rules=MAP * ~NOTFOUND", f"--user-data-dir={profile}",
             f"--window-size={SIZE[0]},{SIZE[1]}", f"--virtual-time-budget={budget_ms}",
             "--dump-dom", f"{html.resolve().as_uri()}{fragment}"],
            capture_output=True, timeout=180, env={**os.environ, "HOME": profile},
        )
    return proc.stdout.decode()


def _shown_time(dom: str) -> float:
    return float(re.search(r'<span id="time">([0-9.]+)</span>', dom).group(1))


@needs_chromium
@pytest.mark.browser
def test_player_readout_follows_the_page_clock_and_the_fragment(result, planar3_page):
    t_f = result.t_f
    frozen = dump_dom(planar3_page, "#t=1.2", 1500)
    assert _shown_time(frozen) == pytest.approx(1.2)
    assert "motion, T_f = " in frozen and "active constraint: joint1 effort" in frozen
    settling = dump_dom(planar3_page, f"#t={t_f + 0.3:.3f}", 1500)
    assert "settle (goal held since T_f" in settling
    # Playing: the shown time advances with the page's (virtual) clock.
    early, late = (_shown_time(dump_dom(planar3_page, "", ms)) for ms in (1200, 2200))
    # later (or looped); the exact step depends on how fast the browser runs, so only
    # that it moves is checked
    assert late != early


def test_page_carries_the_player_settings(result, planar3_page):
    html = planar3_page.read_text(encoding="utf-8")
    player = json.loads(re.search(r"var player = (\{.*?\});", html).group(1))
    assert player["t_f"] == pytest.approx(result.t_f)
    assert player["end"] == pytest.approx(result.rollout.t[-1])
    # The settle phase is cut once the arm is at rest, so the loop is mostly motion.
    assert player["t_f"] < player["loop_end"] < player["end"]
    assert player["active_time"] == pytest.approx(result.active.time)
    for element in ('id="play"', 'id="slider"', 'id="time"', 'id="speed"'):
        assert element in html


def test_link_colours_come_from_urdf_then_collada():
    source = resolve_robot("ur5")
    robot = RobotModel.from_urdf(source.urdf, package_dirs=source.package_dirs)
    collision = geometry.load_geometry(robot, "collision")
    colours = geometry.geometry_colours(robot, collision, "collision")
    by_link = {o.name: c for o, c in zip(collision.geometryObjects, colours, strict=True)}
    rgba, source_kind = by_link["shoulder_link_0"]
    assert source_kind == "visual"  # from the link's visual Collada mesh
    np.testing.assert_allclose(rgba, (0.3136, 0.4344, 0.512, 1.0))  # its "blau" material
    planar = RobotModel.from_urdf(PLANAR3)
    visual = geometry.load_geometry(planar, "visual")
    colours = dict(zip([o.name for o in visual.geometryObjects],
                       geometry.geometry_colours(planar, visual, "visual"), strict=True))
    assert colours["link1_0"] == ((0.95, 0.45, 0.10, 1.0), "urdf")  # a named material


def test_collada_meshes_keep_their_material_colours():
    pytest.importorskip("collada")
    source = resolve_robot("ur5")
    robot = RobotModel.from_urdf(source.urdf, package_dirs=source.package_dirs)
    visual = geometry.load_geometry(robot, "visual")
    (upper,) = [o for o in visual.geometryObjects if o.name == "upper_arm_link_0"]
    parts = geometry.collada_parts(upper)
    assert len(parts) >= 3  # blue caps, dark rings, grey tube
    greys = [c for _, _, c in parts if abs(c[0] - c[2]) < 0.01]
    assert any(c[0] > 0.35 for c in greys)  # the light tube ("Rohr")


def test_tube_follows_its_polyline():
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1]])
    vertices, faces = page.tube_mesh(pts, 0.05)
    assert vertices.shape == (4 * 8, 3) and faces.max() < len(vertices)
    for k, p in enumerate(pts):
        ring = vertices[8 * k:8 * k + 8]
        np.testing.assert_allclose(np.linalg.norm(ring - p, axis=1), 0.05, rtol=1e-9)
    assert page.tube_mesh(np.zeros((3, 3)), 0.05) is None


def test_missing_meshes_one_warning_and_capsules_keep_the_motion_visible(tmp_path, caplog):
    # Every visual of planar3 a mesh of a package that is not there (an xArm6 without
    # its description package): one warning with the count and the --package-dir to give,
    # and capsules along the joints that move with the motion.
    text = re.sub(r"<geometry>.*?</geometry>",
                  lambda m: f'<geometry><mesh filename="package://arm_description/meshes/'
                            f'{m.start()}.stl"/></geometry>', PLANAR3.read_text())
    urdf = tmp_path / "planar3_meshes.urdf"
    urdf.write_text(text)
    robot = RobotModel.from_urdf(urdf)
    with caplog.at_level(logging.WARNING, logger="planner.output.geometry"):
        html = page.render_page(robot, _synthetic_motion(robot))
    warnings_ = [r.getMessage() for r in caplog.records]
    assert len(warnings_) == 1, warnings_
    (line,) = warnings_
    assert line.startswith("warning: 5 of 5 visual meshes of planar3 were not found")
    assert "--package-dir DIR" in line and "'arm_description/'" in line
    assert "capsules along the joints" in line
    commands = scene_commands(html)
    drawn = [c["path"] for c in commands if c["type"] == "set_object"
             and "/robot/" in c["path"]]
    capsules = [p for p in drawn if "capsule" in p]
    # base -> joint1 has no length (joint1 at the origin); joint1 -> joint2, joint2 ->
    # joint3, joint3 -> tip: one capsule each (a cylinder and two spheres)
    assert len({p.rsplit("/", 1)[0] for p in capsules}) == 3
    clips = _animation(commands)["animations"]
    moving = [c for c in clips if "capsule" in c["path"]]
    assert len(moving) == 3
    for clip in moving:
        _, values = _track(clip["clip"], ".position")
        assert np.ptp(values, axis=0).max() > 0.05  # [m]: it moves with the arm


def test_missing_collision_meshes_fall_back_to_complete_visuals(tmp_path, caplog):
    text = PLANAR3.read_text().replace(
        "</visual>", '</visual><collision><geometry><mesh filename="package://gone/c.stl"/>'
        "</geometry></collision>")
    urdf = tmp_path / "planar3_collision.urdf"
    urdf.write_text(text)
    robot = RobotModel.from_urdf(urdf)
    with caplog.at_level(logging.WARNING, logger="planner.output.geometry"):
        kind, geom = geometry.choose_geometry(robot, "collision")
    assert kind == "visual" and geom.ngeoms == 5
    assert not any(o.name.startswith("capsule") for o in geom.geometryObjects)
    (record,) = caplog.records
    assert "5 of 5 collision meshes" in record.getMessage()
    assert "its visual geometry instead" in record.getMessage()
