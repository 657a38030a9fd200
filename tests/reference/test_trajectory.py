import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner.core.exceptions import ConfigError
from planner.reference.polynomial import PolynomialTrajectory

finite = st.floats(-10, 10, allow_nan=False)
vec3 = st.lists(finite, min_size=3, max_size=3)


@pytest.mark.parametrize("order", [3, 5])
def test_rest_to_rest_boundary_conditions(order):
    y0, yf, T = np.array([1.7317, 1.5853, 1.0472]), np.array([-1.2, 0.78, 2.618]), 1.3
    p = PolynomialTrajectory.from_boundary(order, T, y0, yf)
    np.testing.assert_allclose(p.evaluate(0.0), y0, atol=1e-12)
    np.testing.assert_allclose(p.evaluate(T), yf, atol=1e-12)
    np.testing.assert_allclose(p.evaluate(0.0, 1), 0, atol=1e-12)
    np.testing.assert_allclose(p.evaluate(T, 1), 0, atol=1e-12)
    if order == 5:
        np.testing.assert_allclose(p.evaluate(0.0, 2), 0, atol=1e-12)
        np.testing.assert_allclose(p.evaluate(T, 2), 0, atol=1e-10)


def test_paper_coefficients_are_reproduced():
    """The paper prints x = 1.7317 - 5.2779 t^2 + 2.7257 t^3 for T = 1.290893 s."""
    z0, zf = [1.7317, 1.5853, 1.0472], [-1.2, 0.78, 2.6180]
    cubic = PolynomialTrajectory.from_boundary(3, 1.290893, z0, zf)
    assert cubic.format(["x", "y", "theta"]) == [
        "x = 1.7317 - 5.2779 t^2 + 2.7257 t^3",
        "y = 1.5853 - 1.4498 t^2 + 0.7487 t^3",
        "theta = 1.0472 + 2.8279 t^2 - 1.4604 t^3",
    ]
    quintic = PolynomialTrajectory.from_boundary(5, 1.610158, z0, zf)
    assert quintic.format(["x"])[0] == "x = 1.7317 - 7.0229 t^3 + 6.5424 t^4 - 1.6253 t^5"


@settings(max_examples=60, deadline=None)
@given(vec3, vec3, vec3, vec3, st.floats(0.05, 20))
def test_cubic_meets_general_boundary_velocities(y0, yf, v0, vf, T):
    p = PolynomialTrajectory.from_boundary(3, T, y0, yf, v0, vf)
    scale = 1 + max(map(abs, y0 + yf + v0 + vf))
    np.testing.assert_allclose(p.evaluate(0.0), y0, atol=1e-9 * scale)
    np.testing.assert_allclose(p.evaluate(T), yf, atol=1e-7 * scale)
    np.testing.assert_allclose(p.evaluate(0.0, 1), v0, atol=1e-9 * scale)
    np.testing.assert_allclose(p.evaluate(T, 1), vf, atol=1e-6 * scale / min(T, 1))


@settings(max_examples=60, deadline=None)
@given(vec3, vec3, vec3, vec3, vec3, vec3, st.floats(0.05, 20))
def test_quintic_meets_boundary_velocities_and_accelerations(y0, yf, v0, vf, a0, af, T):
    p = PolynomialTrajectory.from_boundary(5, T, y0, yf, v0, vf, a0, af)
    scale = (1 + max(map(abs, y0 + yf + v0 + vf + a0 + af))) / min(T, 1) ** 2
    for deriv, start, end in ((0, y0, yf), (1, v0, vf), (2, a0, af)):
        np.testing.assert_allclose(p.evaluate(0.0, deriv), start, atol=1e-8 * scale)
        np.testing.assert_allclose(p.evaluate(T, deriv), end, atol=1e-6 * scale)


def test_derivative_matches_finite_difference():
    p = PolynomialTrajectory.from_boundary(5, 2.0, [0.0, 1.0], [1.0, -1.0], [0.3, 0], [0, 0.2])
    t, h = 0.7, 1e-6
    fd = (p.evaluate(t + h) - p.evaluate(t - h)) / (2 * h)
    np.testing.assert_allclose(p.evaluate(t, 1), fd, rtol=1e-6)


def test_holds_goal_after_duration():
    p = PolynomialTrajectory.from_boundary(5, 1.0, [0.0], [2.0])
    np.testing.assert_allclose(p.evaluate(5.0), [2.0])


@pytest.mark.parametrize("order", [0, 1, 2, 4, 7])
def test_unsupported_order_is_rejected(order):
    with pytest.raises(ConfigError, match="choose 3"):
        PolynomialTrajectory.from_boundary(order, 1.0, [0.0], [1.0])


@pytest.mark.parametrize("T", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_duration_is_rejected(T):
    with pytest.raises(ConfigError, match="positive"):
        PolynomialTrajectory.from_boundary(3, T, [0.0], [1.0])


# Properties the boundary-condition tests above do not cover: the shape of a rest-to-rest
# move between the boundaries, and the boundary poses of the 6-D pose reference.

@settings(max_examples=60, deadline=None)
@given(st.sampled_from([3, 5]), vec3, vec3, st.floats(0.05, 20))
def test_rest_to_rest_never_overshoots_and_peaks_mid_way(order, y0, yf, T):
    """From rest to rest every component moves monotonically from y0 to yf (it never
    leaves the interval between them) and its speed peaks at T/2 at 3/2 (cubic) or
    15/8 (quintic) times the mean speed |yf - y0| / T."""
    p = PolynomialTrajectory.from_boundary(order, T, y0, yf)
    y0, yf = np.array(y0), np.array(yf)
    t = np.linspace(0.0, T, 401)
    y, v = p.evaluate(t), p.evaluate(t, 1)
    tol = 1e-9 * (1 + np.abs(y0) + np.abs(yf))
    assert np.all(y >= np.minimum(y0, yf) - tol) and np.all(y <= np.maximum(y0, yf) + tol)
    assert np.all(v * np.sign(yf - y0) >= -1e-9 * (1 + np.abs(yf - y0)) / T)
    peak = {3: 1.5, 5: 1.875}[order] * np.abs(yf - y0) / T
    np.testing.assert_allclose(np.abs(p.evaluate(T / 2, 1)), peak, rtol=1e-9, atol=1e-12)
    assert np.all(np.abs(v) <= peak + 1e-9 * (1 + peak))


@settings(max_examples=40, deadline=None)
@given(st.sampled_from([3, 5]), vec3, vec3, st.floats(0.05, 20), st.floats(0, 1))
def test_rest_to_rest_scales_with_the_duration(order, y0, yf, T, s):
    """y_T(s T) = y_1(s): the motion time only stretches the same path in time."""
    unit = PolynomialTrajectory.from_boundary(order, 1.0, y0, yf)
    p = PolynomialTrajectory.from_boundary(order, T, y0, yf)
    scale = 1 + max(map(abs, y0 + yf))
    np.testing.assert_allclose(p.evaluate(s * T), unit.evaluate(s), atol=1e-9 * scale)
    np.testing.assert_allclose(p.evaluate(s * T, 1) * T, unit.evaluate(s, 1), atol=1e-8 * scale)


rotvec = st.lists(st.floats(-1.7, 1.7), min_size=3, max_size=3)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([3, 5]), vec3, rotvec, vec3, rotvec, st.floats(0.1, 5))
def test_pose_reference_starts_and_ends_at_the_given_poses(order, p0, w0, pf, dw, T):
    """The 6-D reference starts at the start pose and ends (and stays) at the goal pose,
    orientation included, at rest, for any goal less than a half turn from the start."""
    import pinocchio as pin

    from planner.model.task_space import COMPONENTS, TaskSpace
    from planner.reference.pose import PoseReference

    assume(np.linalg.norm(dw) < np.pi - 1e-3)
    R0 = pin.exp3(np.array(w0))
    start = pin.SE3(R0, np.array(p0))
    goal = pin.SE3(pin.exp3(np.array(dw)) @ R0, np.array(pf))
    task = TaskSpace.create(COMPONENTS, R0)
    ref = PoseReference.create(task, start, goal, order, T)
    dt = T / 50
    pos, rot, _ = ref.sample(dt, 61)  # to 1.2 T: past the end the goal is held
    np.testing.assert_allclose(pos[0], start.translation, atol=1e-12)
    np.testing.assert_allclose(rot[0], start.rotation, atol=1e-12)
    for k in (50, 60):
        np.testing.assert_allclose(pos[k], goal.translation, atol=1e-8 * (1 + max(map(abs, pf))))
        np.testing.assert_allclose(rot[k], goal.rotation, atol=1e-9)
    for deriv in (1,) if order == 3 else (1, 2):
        np.testing.assert_allclose(ref.poly.evaluate(0.0, deriv), 0, atol=1e-12)
        np.testing.assert_allclose(ref.poly.evaluate(T, deriv), 0, atol=1e-6)
    # every sample is a proper rotation
    np.testing.assert_allclose(rot @ rot.transpose(0, 2, 1), np.broadcast_to(np.eye(3),
                               rot.shape), atol=1e-12)
