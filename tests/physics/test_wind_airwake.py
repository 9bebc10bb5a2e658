"""Tests of the ship air wake (2.12)-(2.21): marl_sampling.wind.airwake."""

from __future__ import annotations

import functools
import math
import re

import numpy as np
import pytest
from numba import njit

from marl_sampling.wind.airwake import ShipAirwake, airwake_add, invert_step_map
from marl_sampling.wind.base import KIND_AIRWAKE
from marl_sampling.wind.uniform import UniformWind
from tests.twins import airwake as twin

U = 3.0
H = 1.0


def xz_points(x, z, y=0.0):
    """Inertial points of ship-frame ``x`` and ``z_up`` for the default (unrotated) ship."""
    x, z, y = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (x, z, y)))
    return np.column_stack([x.ravel(), y.ravel(), z.ravel()])


def is_air(x, z, h=H):
    return ~((z < 0) | ((x < 0) & (z < h)))


def dense_air_zeta(h=H):
    """``pi (x + i z_up)/h`` of a dense grid of air points, with points 1e-9..1e-6 from both
    corners and out to |z| = 1e3 h."""
    xs = np.concatenate(
        [np.linspace(-20, 20, 401), -np.logspace(-9, 3, 100), np.logspace(-9, 3, 100), [0.0]]
    )
    zs = np.concatenate(
        [
            np.linspace(0, 20, 201),
            h + np.logspace(-9, 3, 100),
            h - np.logspace(-9, 0, 60),
            np.logspace(-9, 3, 100),
            [0.0, h],
        ]
    )
    x, z = (a.ravel() for a in np.meshgrid(xs * h, zs * h))
    # polar rings 1e-6 h around the separation corner and the foot of the step
    ang = np.linspace(-0.5 * np.pi, np.pi, 181)
    ring = 1e-6 * h * np.exp(1j * ang)
    foot = 1e-6 * h * np.exp(1j * np.linspace(0.0, 0.5 * np.pi, 91))
    z_c = np.concatenate([x + 1j * z, 1j * h + ring, foot])
    z_c = z_c[is_air(z_c.real, z_c.imag, h)]
    return np.pi * z_c / h


# ----------------------------------------------------------------------------- the inverse map


def test_inverse_map_round_trip_on_dense_grid():
    zeta = dense_air_zeta()
    assert zeta.size > 100_000
    w = invert_step_map(zeta)
    assert np.all(np.isfinite(w))
    err = np.abs(np.sinh(w) + w - zeta) / (1.0 + np.abs(zeta))
    assert err.max() < 2e-13
    # W stays in the half strip
    assert w.real.min() >= 0.0
    assert w.imag.min() >= 0.0
    assert w.imag.max() <= np.pi


def test_inverse_map_round_trip_near_corners_random():
    rng = np.random.default_rng(7)
    r = 10 ** rng.uniform(-9, 0.5, 20_000)
    corner = 1j * np.pi + r * np.exp(1j * rng.uniform(-0.5 * np.pi, np.pi, r.size))
    foot = r * np.exp(1j * rng.uniform(0.0, 0.5 * np.pi, r.size))
    zeta = np.concatenate([corner, foot])
    zeta = np.concatenate([zeta[is_air(zeta.real, zeta.imag, np.pi)], [1j * np.pi, 0.0]])
    assert zeta.size > 39_000
    w = invert_step_map(zeta)
    err = np.abs(np.sinh(w) + w - zeta) / (1.0 + np.abs(zeta))
    assert err.max() < 2e-13
    assert w[-2] == pytest.approx(1j * np.pi, abs=1e-15)
    assert w[-1] == 0.0


def test_inverse_map_sends_ship_surface_to_strip_edges():
    b = np.linspace(0.01, 10.0, 200)
    deck = invert_step_map(np.pi * b + 0j)  # z_up = 0, x > 0
    face = invert_step_map(1j * np.pi * np.linspace(0.01, 0.99, 99))  # x = 0, 0 < z_up < h
    roof = invert_step_map(-np.pi * b + 1j * np.pi)  # z_up = h, x < 0
    assert np.abs(deck.imag).max() < 1e-12
    assert np.abs(face.real).max() < 1e-12
    assert np.abs(roof.imag - np.pi).max() < 1e-12
    # each edge is traversed monotonically
    assert np.all(np.diff(deck.real) > 0)
    assert np.all(np.diff(face.imag) > 0)
    assert np.all(np.diff(roof.real) > 0)


# ----------------------------------------------------------------------------- physics


@pytest.mark.parametrize(
    "x, z",
    [(-1e3, 2.0), (1e3, 2.0), (0.0, 1e3), (-700.0, 700.0)],
    ids=["upstream", "downstream", "above", "upstream-above"],
)
def test_far_field_tends_to_free_stream(x, z):
    field = ShipAirwake()
    far = field.velocity(xz_points(x * H, z * H))[0]
    # the deviation from U_inf decays like 1/|Z| ~ h/(pi |z|): 3e-4 U at |z| = 1e3 h
    assert np.abs(far - [U, 0.0, 0.0]).max() < 2e-3 * U
    near = field.velocity(xz_points(0.1 * x * H, max(0.1 * z, 2.0) * H))[0]
    assert np.abs(far - [U, 0, 0]).max() < 0.25 * np.abs(near - [U, 0, 0]).max()


def test_no_flow_through_the_ship_surface():
    field = ShipAirwake()
    x = np.concatenate([np.linspace(0.05, 1.8, 40), np.linspace(2.0, 10.0, 40)])
    for z in (0.0, 1e-9):  # on the deck and just above it
        v = field.velocity(xz_points(x * H, z))
        assert np.abs(v[:, 2]).max() < 1e-8 * U
        assert np.abs(v[:, 0]).min() > 1e-3 * U  # the flow is along the deck, not stopped
    zf = np.linspace(0.05, 0.95, 40) * H
    for x0 in (0.0, 1e-9):  # on the step face and just behind it
        v = field.velocity(xz_points(x0, zf))
        assert np.abs(v[:, 0]).max() < 1e-8 * U
        assert np.abs(v[:, 2]).min() > 1e-3 * U
    xr = -np.linspace(0.05, 10.0, 40) * H
    for dz in (0.0, 1e-9):  # on the hangar roof and just above it
        v = field.velocity(xz_points(xr, H + dz))
        assert np.abs(v[:, 2]).max() < 1e-8 * U
        assert np.abs(v[:, 0]).min() > 1e-3 * U


def test_recirculation_behind_the_step_and_stagnation_points():
    field = ShipAirwake()
    xr, zr = field.reattachment_xz
    assert zr == 0.0 and 1.0 < xr < 3.0
    inside = field.velocity(xz_points(np.linspace(0.05, xr - 0.05, 30), 0.0))
    outside = field.velocity(xz_points(np.linspace(xr + 0.05, 8.0, 30), 0.0))
    assert np.all(inside[:, 0] < 0.0)  # reversed flow on the deck under the bubble
    assert np.all(outside[:, 0] > 0.0)
    stagnation = field.velocity(xz_points([xr, 0.0, 0.0], [0.0, 0.0, H]))
    assert np.abs(stagnation).max() < 1e-6 * U
    # at the separation corner the speed vanishes like r^(1/3) (finite flow there)
    q = [np.linalg.norm(field.velocity(xz_points(r, H + r))[0]) for r in (1e-9, 1e-6, 1e-3)]
    assert q[0] < 1e-2 * U
    assert q[1] / q[2] == pytest.approx(0.1, rel=0.05)
    assert q[0] / q[1] == pytest.approx(0.1, rel=0.05)


def test_finite_in_the_air_and_zero_inside_the_ship():
    field = ShipAirwake()
    x, z = np.meshgrid(np.linspace(-5, 10, 301), np.linspace(-2, 10, 241))
    x = np.concatenate([x.ravel(), [0.0, 0.0, -1e-9, 1e-9, 0.0], field.vortex_xz[:1]])
    z = np.concatenate([z.ravel(), [H, 0.0, H - 1e-9, H - 1e-9, -1e-12], field.vortex_xz[1:]])
    v = field.velocity(xz_points(x, z))
    assert np.all(np.isfinite(v))
    solid = ~is_air(x, z)
    assert solid.sum() > 5000
    assert np.all(v[solid] == 0.0)
    assert np.all(v[:, 1] == 0.0)  # w_y = 0 (2.20)
    assert np.count_nonzero(np.linalg.norm(v[~solid], axis=1) > 1e-3) > 0.99 * (~solid).sum()


def _q_2_17(X, Y, p, s):
    return (
        math.sqrt(
            ((X - 2 * p - 1) ** 2 + Y**2)
            / (((X - p) ** 2 + (Y + s) ** 2) * ((X - p) ** 2 + (Y - s) ** 2))
        )
        * (((X + 1) ** 2 + Y**2) * ((X - 1) ** 2 + Y**2)) ** 0.25
    )


def _theta_2_18(X, Y, p, s):
    return (
        math.atan((Y + s) / (X - p))
        + math.atan((Y - s) / (X - p))
        - 0.5 * math.atan(Y / (X - 1))
        - math.atan(Y / (X - 2 * p - 1))
        - 0.5 * math.atan(Y / (X + 1))
    )


@pytest.mark.parametrize("p, s", [(1.5, 1.0), (0.7, 0.4), (3.0, 2.5)])
def test_speed_matches_2_17_and_direction_matches_2_18(p, s):
    field = ShipAirwake(speed=U, step_height=2.0, vortex_p=p, vortex_s=s, vortex_core=0.0)
    # speed anywhere in the upper half Z-plane
    zs = [complex(-3, 0.5), complex(0.2, 0.7), complex(p, 2 * s), complex(-0.5, 0.2)]
    # direction where every arctan of (2.18) has a positive denominator (X > 2p + 1, X > 1)
    zd = [complex(2 * p + 1.5, 0.3), complex(2 * p + 4, 2.0), complex(2 * p + 9, 5.0)]
    for Z in zs + zd:
        zp = twin.forward_map(Z, 2.0)
        v = field.velocity([[zp.real, 0.0, zp.imag]])[0]
        assert np.linalg.norm(v) == pytest.approx(U * _q_2_17(Z.real, Z.imag, p, s), rel=1e-9)
        if Z in zd:
            theta = math.atan2(v[2], v[0])
            d = (theta - _theta_2_18(Z.real, Z.imag, p, s) + math.pi) % (2 * math.pi) - math.pi
            assert abs(d) < 1e-9


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"speed": 7.0, "step_height": 2.5, "vortex_p": 0.3, "vortex_s": 0.6},
        {"origin": (3.0, -2.0, 1.5), "heading": 2.1, "vortex_core": 0.3},
        {"vortex_p": -0.6, "vortex_s": 1.7, "heading": -0.4},
    ],
)
def test_numpy_twin_agrees_with_numba_kernel(kwargs):
    field = ShipAirwake(**kwargs)
    rng = np.random.default_rng(3)
    n = 20_000
    h = field.step_height
    local = np.column_stack(
        [rng.uniform(-3, 8, n) * h, rng.uniform(-2, 2, n), rng.uniform(-0.5, 4, n) * h]
    )
    pts = field.to_inertial(local[:, 0], local[:, 2], local[:, 1])
    got = field.velocity(pts)
    want = twin.velocity(
        pts,
        speed=field.speed,
        h=h,
        p=field.vortex_p,
        s=field.vortex_s,
        origin=field.origin,
        heading=field.heading,
        core=field.vortex_core,
    )
    scale = field.speed + np.linalg.norm(got, axis=1)
    assert np.all(np.abs(got - want).max(axis=1) <= 1e-10 * scale)
    assert np.count_nonzero(np.linalg.norm(got, axis=1)) > 0.5 * n


def _stream_function(field, x, z):
    """``Im 2h Omega`` (2.12) at ship-frame air points, through the kernel's inverse map."""
    h = field.step_height
    w = invert_step_map(np.pi * (np.asarray(x) + 1j * np.asarray(z)) / h)
    return twin.potential_z(np.cosh(w), field.speed, h, field.vortex_p, field.vortex_s).imag


def test_velocity_is_the_curl_of_the_stream_function():
    field = ShipAirwake(vortex_core=0.0)  # the stream function of the point vortex (2.12)
    rng = np.random.default_rng(11)
    x = rng.uniform(-2, 6, 3000)
    z = rng.uniform(0, 3, 3000)
    xv, zv = field.vortex_xz
    keep = (
        (np.abs(x) > 0.05)
        & (z > 0.05)
        & (np.abs(z - H) > 0.05)
        & (np.hypot(x - xv, z - zv) > 0.1)
        & is_air(x, z)
    )
    x, z = x[keep], z[keep]
    eps = 1e-5
    psi = functools.partial(_stream_function, field)
    dpsi_dz = (psi(x, z + eps) - psi(x, z - eps)) / (2 * eps)
    dpsi_dx = (psi(x + eps, z) - psi(x - eps, z)) / (2 * eps)
    v = field.velocity(xz_points(x, z))
    assert np.abs(v[:, 0] - dpsi_dz).max() < 1e-5 * U
    assert np.abs(v[:, 2] + dpsi_dx).max() < 1e-5 * U


def test_stream_function_is_constant_on_the_ship_surface():
    field = ShipAirwake()
    b = np.linspace(0.0, 10.0, 101)
    surface = [
        (b, 0 * b),  # deck
        (0 * b, np.linspace(0.0, H, 101)),  # step face
        (-b, H + 0 * b),  # roof
    ]
    for x, z in surface:
        assert np.abs(_stream_function(field, x, z)).max() < 1e-9 * U * H
    # the dividing streamline psi = 0 wraps the recirculation bubble around the vortex
    xv, zv = field.vortex_xz
    assert _stream_function(field, np.array([xv + 0.05]), np.array([zv]))[0] < 0.0
    assert _stream_function(field, np.array([xv]), np.array([3.0 * H]))[0] > 0.0


# ----------------------------------------------------------------------------- frames


def test_heading_rotation_rotates_the_field():
    origin = (1.0, -2.0, 0.5)
    a = ShipAirwake(origin=origin, heading=0.3)
    b = ShipAirwake(origin=origin, heading=0.3 + math.pi / 2)
    rng = np.random.default_rng(5)
    pts = rng.uniform([-4, -4, 0], [6, 6, 3], (2000, 3))
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    o = np.asarray(origin)
    rotated = (pts - o) @ rot.T + o
    va = a.velocity(pts)
    np.testing.assert_allclose(b.velocity(rotated), va @ rot.T, rtol=1e-10, atol=1e-10)
    # horizontal wind is along the heading; none along the span
    span = np.array([-math.sin(0.3), math.cos(0.3), 0.0])
    assert np.abs(va @ span).max() < 1e-12
    assert np.abs(va).max() > 1.0


def test_origin_translates_the_field_and_span_is_uniform():
    rng = np.random.default_rng(6)
    pts = rng.uniform([-4, -4, 0], [6, 6, 3], (2000, 3))
    shift = np.array([10.0, -3.0, 2.0])
    a = ShipAirwake()
    b = ShipAirwake(origin=tuple(shift))
    np.testing.assert_allclose(b.velocity(pts + shift), a.velocity(pts), rtol=1e-12, atol=1e-12)
    moved = pts + [0.0, 123.0, 0.0]
    np.testing.assert_array_equal(a.velocity(moved), a.velocity(pts))
    assert b.velocity([[10.5, -3.0, 2.5]])[0, 0] != 0.0


def test_frame_helpers_and_properties():
    field = ShipAirwake(step_height=2.0, origin=(1.0, 2.0, 3.0), heading=0.7)
    x = np.array([0.5, -1.0, 3.0])
    z = np.array([0.1, 2.5, 1.0])
    xs, zs = field.ship_frame(field.to_inertial(x, z, span=4.0))
    np.testing.assert_allclose(xs, x, atol=1e-12)
    np.testing.assert_allclose(zs, z, atol=1e-12)
    zv = twin.forward_map(complex(field.vortex_p, field.vortex_s), 2.0)
    assert field.vortex_xz == pytest.approx((zv.real, zv.imag), abs=1e-12)
    xr, zr = field.reattachment_xz
    assert zr == 0.0
    assert np.abs(field.velocity(field.to_inertial(xr, 0.0))).max() < 1e-9
    # -1 < p <= 0: the flow reattaches on the step face (Z = 2p + 1 in [-1, 1])
    face = ShipAirwake(vortex_p=-0.5)
    assert face.reattachment_xz == pytest.approx((0.0, 1.0 / math.pi + 0.5), abs=1e-12)
    np.testing.assert_allclose(field.direction, [math.cos(0.7), math.sin(0.7), 0.0])


# ----------------------------------------------------------------------------- the vortex core


def test_vortex_core_bounds_the_speed_and_keeps_the_directions():
    point = ShipAirwake(vortex_core=0.0)
    cored = ShipAirwake(vortex_core=0.2)
    xv, zv = point.vortex_xz
    r = np.geomspace(1e-8, 0.3, 50)
    pts = xz_points(xv + r, zv)
    vp, vc = point.velocity(pts), cored.velocity(pts)
    assert np.linalg.norm(vp[0]) > 1e6  # the point vortex: speed ~ 1/r
    assert np.linalg.norm(vc, axis=1).max() < 10 * U
    assert np.linalg.norm(vc[0]) < 1e-3 * U
    unit = vp / np.linalg.norm(vp, axis=1, keepdims=True)
    np.testing.assert_allclose(vc / np.linalg.norm(vc, axis=1, keepdims=True), unit, atol=1e-9)
    far = xz_points([5.0, -3.0], [2.0, 3.0])
    np.testing.assert_allclose(cored.velocity(far), point.velocity(far), rtol=0.05)


# ----------------------------------------------------------------------------- the kernel


@njit
def _nested(params, points, owners, t, out):
    """A caller shaped like ``marl_sampling.wind.kernel.wind_batch``: a slice of a longer block."""
    out[:, :] = 1.0
    block = params[2 : params.shape[0]]
    airwake_add(block, points, owners, t, out)


def test_kernel_adds_and_compiles_inside_another_kernel():
    field = ShipAirwake(heading=0.4, origin=(0.5, 0.0, 0.2), vortex_core=0.05)
    pts = np.random.default_rng(8).uniform([-3, -3, 0], [6, 3, 3], (500, 3))
    out = np.empty_like(pts)
    params = np.concatenate([[9.0, 9.0], field._params()])
    _nested(params, pts, np.full(len(pts), -1, np.int64), 0.0, out)
    np.testing.assert_allclose(out - 1.0, field.velocity(pts), rtol=0, atol=1e-14)
    # steady: t is ignored
    np.testing.assert_array_equal(field.velocity(pts, 5.0), field.velocity(pts, 0.0))


def test_kernel_spec_and_sum():
    field = ShipAirwake()
    spec = field.kernel_spec()
    assert spec.codes.tolist() == [KIND_AIRWAKE]
    assert spec.params.dtype == np.float64 and spec.params.shape == (10,)
    pts = xz_points([3.0, -1.0], [0.5, 2.0])
    gust = UniformWind(speed=1.0, heading=0.0)
    np.testing.assert_allclose((field + gust).velocity(pts), field.velocity(pts) + [1, 0, 0])
    assert ShipAirwake(origin=[1, 2, 3]) == ShipAirwake(origin=(1.0, 2.0, 3.0))
    assert hash(ShipAirwake(origin=[1, 2, 3])) == hash(ShipAirwake(origin=(1.0, 2.0, 3.0)))


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"speed": -1.0}, "ShipAirwake.speed"),
        ({"speed": "fast"}, "ShipAirwake.speed"),
        ({"step_height": -1.0}, "ShipAirwake.step_height"),
        ({"step_height": 0.0}, "ShipAirwake.step_height"),
        ({"vortex_s": 0.0}, "ShipAirwake.vortex_s"),
        ({"vortex_p": -1.0}, "ShipAirwake.vortex_p"),
        ({"vortex_p": float("nan")}, "ShipAirwake.vortex_p"),
        ({"origin": (0.0, 0.0)}, "ShipAirwake.origin"),
        ({"origin": (0.0, 0.0, float("inf"))}, "ShipAirwake.origin"),
        ({"heading": float("nan")}, "ShipAirwake.heading"),
        ({"vortex_core": -0.1}, "ShipAirwake.vortex_core"),
    ],
)
def test_bad_config_raises_naming_the_field(kwargs, name):
    with pytest.raises(ValueError, match=re.escape(name)):
        ShipAirwake(**kwargs)


def test_bad_config_messages():
    with pytest.raises(ValueError, match=r"step_height must be positive, got -1\.0"):
        ShipAirwake(step_height=-1.0)
    with pytest.raises(ValueError, match=r"greater than -1 .*separation corner.*got -2"):
        ShipAirwake(vortex_p=-2)


def test_velocity_rejects_wrong_shape():
    field = ShipAirwake()
    with pytest.raises(ValueError, match="points"):
        field.velocity(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="points"):
        field.velocity([[0.0, 0.0, float("nan")]])
