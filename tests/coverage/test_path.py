"""Path coordinates and the R-domain control of section 5.4, (5.22)–(5.26), Fig. 5.5."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_sampling.coverage.path import ClosedPath
from marl_sampling.coverage.stc import points_in_polygon, stc_path
from tests.twins.coverage import nearest_on_closed_polyline

TWO_PI = 2 * math.pi


def lawnmower(corner_radius=0.0):
    """The STC path of a 3 x 3 block of 2 x 2 cells: six lanes one unit apart."""
    stc = stc_path(np.ones((3, 3), dtype=bool), origin=(-3.0, -3.0), cell=2.0)
    return ClosedPath(stc.vertices, corner_radius=corner_radius)


def circle(radius=2.0):
    """A square with corners rounded by its half side: a circle made of four arcs."""
    square = radius * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    return ClosedPath(square, corner_radius=radius, arc_points=500)


def test_arc_length_lookup_tangent_and_normal():
    path = lawnmower(corner_radius=0.5)
    theta = np.linspace(0, TWO_PI, 400, endpoint=False)
    np.testing.assert_allclose(path.point(theta), path.point(theta + TWO_PI), atol=1e-12)
    np.testing.assert_allclose(path.point(0.0), path.vertices[0])
    np.testing.assert_allclose(np.linalg.norm(path.tangent(theta), axis=1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(path.derivative(theta), axis=1), path.length / TWO_PI)
    # the arc length of the polyline between theta's grows as theta does
    chord = np.linalg.norm(np.diff(path.point(theta), axis=0), axis=1).sum()
    assert chord == pytest.approx(path.length * (1 - 1 / 400), rel=2e-3)
    # counterclockwise: the left normal points inside
    inside = path.point(theta) + 0.05 * path.normal(theta)
    assert points_in_polygon(inside, path.vertices).all()
    # the tangent is continuous with rounded corners
    jumps = np.abs(np.diff(np.unwrap(path.heading(np.linspace(0, TWO_PI, 20000)))))
    assert jumps.max() < 0.02
    # curvature: 0 on the lanes, 1 / r on the arcs
    kappa = np.abs(path.curvature(theta))
    assert np.all((kappa == 0.0) | (np.abs(kappa - 2.0) < 0.02))
    assert circle(2.0).curvature(1.0) == pytest.approx(0.5, rel=1e-5)


def test_coordinates_invert_the_frame_5_24():
    path = lawnmower(corner_radius=0.5)
    rng = np.random.default_rng(0)
    theta = rng.uniform(0, TWO_PI, 200)
    l = rng.uniform(-0.3, 0.3, 200)
    pts = path.point(theta) + l[:, None] * path.normal(theta)  # (5.24)
    got_l, got_theta = path.coordinates(pts, previous=theta)
    gap = np.abs((got_theta - theta + math.pi) % TWO_PI - math.pi) * path.length / TWO_PI
    assert gap.max() < 0.03  # arc-length units; chords of the arcs differ a little
    assert np.abs(got_l - l).max() < 0.01


def test_kernel_agrees_with_its_numpy_twin():
    path = lawnmower(corner_radius=0.5)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-3.5, 3.5, (300, 2))
    prev = rng.uniform(0, TWO_PI, 300)
    prev[::3] = np.nan
    for tie in (0.0, 0.25, 0.6):
        l, theta = path.coordinates(pts, previous=prev, tie_tolerance=tie)
        s, l_twin = nearest_on_closed_polyline(pts, path.vertices, prev * path.length / TWO_PI, tie)
        np.testing.assert_allclose(theta * path.length / TWO_PI, s, atol=1e-9)
        np.testing.assert_allclose(l, l_twin, atol=1e-12)


def test_continuity_rule_on_the_line_between_two_lanes():
    """5.4: where two tracks are equally near, the theta nearest the previous one is kept, and a
    vehicle crossing the middle line stays with its lane until clearly nearer the other."""
    path = lawnmower()
    mid = np.array([[0.0, 0.5]])  # between the lanes x = -0.5 and x = 0.5
    _, on_left = path.coordinates(np.array([[-0.5, 0.5]]))
    _, on_right = path.coordinates(np.array([[0.5, 0.5]]))
    _, keep_left = path.coordinates(mid, previous=on_left)
    _, keep_right = path.coordinates(mid, previous=on_right)
    np.testing.assert_allclose(path.point(keep_left), [[-0.5, 0.5]], atol=1e-12)
    np.testing.assert_allclose(path.point(keep_right), [[0.5, 0.5]], atol=1e-12)
    prev = on_left
    for x in np.linspace(-0.5, 0.1, 25):  # drift towards the right lane
        l, prev = path.coordinates(np.array([[x, 0.5]]), previous=prev)
    assert path.point(prev)[0, 0] == pytest.approx(-0.5)  # x = 0.1: still within the tolerance
    l, far = path.coordinates(np.array([[0.3, 0.5]]), previous=prev)
    assert path.point(far)[0, 0] == pytest.approx(0.5)  # clearly nearer the right lane


def test_max_distance():
    path = lawnmower()
    with pytest.raises(ValueError, match="max_distance"):
        path.coordinates(np.array([[10.0, 10.0]]), max_distance=1.0)
    l, _ = path.coordinates(np.array([[10.0, 10.0]]))  # no limit: coordinates exist anywhere
    assert abs(l[0]) > 5


def test_velocity_is_the_derivative_of_5_24():
    """(5.25)-(5.26) against a finite difference of X = f + l cos(alpha), Y = g + l sin(alpha)."""
    path = circle(radius=2.0)
    assert path.alpha_rate(1.0) == pytest.approx(1.0, rel=1e-6)  # (L / 2 pi) / rho
    rng = np.random.default_rng(2)
    for _ in range(10):
        theta0, l0 = rng.uniform(0, TWO_PI), rng.uniform(-0.5, 0.5)
        u_l, u_theta = rng.normal(), rng.normal()

        def R(T, theta0=theta0, l0=l0, u_l=u_l, u_theta=u_theta):
            th = theta0 + u_theta * T
            return path.point(th) + (l0 + u_l * T) * path.normal(th)

        h = 1e-4
        fd = (R(h) - R(-h)) / (2 * h)
        got = path.velocity(l0, theta0, u_l, u_theta)
        np.testing.assert_allclose(got, fd, atol=5e-3 * (1 + np.abs(fd).max()))


def test_gradient_control_converges_to_the_path_and_moves_along_it():
    """Theorem 5.4.1 without splay: l -> 0 and dtheta/dT -> 2 pi s_0 / L."""
    path = lawnmower(corner_radius=0.5)
    rng = np.random.default_rng(3)
    x = rng.uniform(-3, 3, (6, 2))
    prev = None
    dT, speed = 0.005, 1.0
    for _ in range(3000):
        v, l, prev = path.follow(x, prev, speed, gain_l=2.0)
        x = x + dT * v
    assert np.abs(l).max() < 0.02
    _, theta1 = path.coordinates(x, prev)
    for _ in range(200):
        v, l, prev = path.follow(x, prev, speed, gain_l=2.0)
        x = x + dT * v
    _, theta2 = path.coordinates(x, prev)
    advance = np.mod(theta2 - theta1, TWO_PI) * path.length / TWO_PI
    np.testing.assert_allclose(advance, 200 * dT * speed, rtol=0.05)


def test_bad_paths():
    with pytest.raises(ValueError, match="3 non-collinear"):
        ClosedPath(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))
    with pytest.raises(ValueError, match="corner_radius"):
        ClosedPath(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), corner_radius=-1.0)
