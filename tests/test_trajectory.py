import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.exceptions import ConfigError
from planner.trajectory import PolynomialTrajectory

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
