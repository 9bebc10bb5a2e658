"""Rotor downwash (2.22)-(2.23), distance below the rotor positive, and the Gaussian jet (3.49)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marl_sampling.wind.base import KIND_JET, KIND_ROTOR_DOWNWASH
from marl_sampling.wind.downwash import JetDownwash, RotorDownwash, jet_add, rotor_downwash_add
from tests.twins.downwash import jet_velocity, rotor_downwash_velocity

R, K, H, VI = 0.127, 1.0, 0.127, 4.0


def one_rotor(hub=(0.0, 0.0, 1.0), axis=None, vi=VI, owner=-1, **kw) -> RotorDownwash:
    return RotorDownwash(hubs=[hub], induced_velocity=vi, axes=axis, owners=owner, **kw)


def random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def rot321(phi, theta, psi):
    """(3.5) as printed."""
    c, s = math.cos, math.sin
    return np.array(
        [
            [c(theta) * c(psi), s(phi) * s(theta) * c(psi) - c(phi) * s(psi),
             c(phi) * s(theta) * c(psi) + s(phi) * s(psi)],
            [c(theta) * s(psi), s(phi) * s(theta) * s(psi) + c(phi) * c(psi),
             c(phi) * s(theta) * s(psi) - s(phi) * c(psi)],
            [-s(theta), s(phi) * c(theta), c(phi) * c(theta)],
        ]
    )  # fmt: skip


# ----------------------------------------------------------------------------- RotorDownwash


def test_defaults_and_params_layout():
    f = RotorDownwash(hubs=[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], induced_velocity=[3.0, 4.5],
                      axes=[[0, 0, 2.0], [0, 1.0, 0]], owners=[-1, 3])  # fmt: skip
    assert f.rotor_radius == 0.127 and f.k == 1.0 and f.h == 0.127 and f.n_rotors == 2
    spec = f.kernel_spec()
    assert spec.codes.tolist() == [KIND_ROTOR_DOWNWASH]
    expected = [2, 0.127, 1.0, 0.127, 1, 2, 3, 0, 0, 1, 3.0, -1, 4, 5, 6, 0, 1, 0, 4.5, 3]
    np.testing.assert_array_equal(spec.params, expected)
    g = RotorDownwash(hubs=[0.0, 0.0, 0.0])
    np.testing.assert_array_equal(g.axes_array, [[0, 0, 1]])
    np.testing.assert_array_equal(g.owners_array, [-1])
    assert g == RotorDownwash(hubs=np.zeros((1, 3)), induced_velocity=4.0, axes=(0, 0, 1))
    assert hash(g) == hash(RotorDownwash(hubs=[[0, 0, 0]]))


def test_rotor_plane_speed_is_vi():
    f = one_rotor()
    v = f.velocity([[0.0, 0.0, 1.0 - 1e-7]])
    np.testing.assert_allclose(v, [[0.0, 0.0, -VI]], rtol=1e-5, atol=0)


def test_far_below_is_twice_vi():
    f = one_rotor()
    v = f.velocity([[0.0, 0.0, 1.0 - 20.0], [0.05, -0.04, 1.0 - 20.0]])
    np.testing.assert_allclose(v, [[0, 0, -2 * VI]] * 2, rtol=1e-12, atol=0)
    np.testing.assert_allclose(f.contracted_radius(20.0), R / math.sqrt(2), rtol=1e-12)


@pytest.mark.parametrize("depth", [0.02, 0.127, 0.3, 1.0])
def test_streamtube_boundary(depth):
    f = one_rotor()
    tanh = math.tanh(K * depth / H)
    radius = R / math.sqrt(1 + tanh)
    z = 1.0 - depth
    for direction in ((1, 0), (0, 1), (-0.6, 0.8)):
        ux, uy = direction
        inside = f.velocity([[ux * radius * (1 - 1e-6), uy * radius * (1 - 1e-6), z]])
        outside = f.velocity([[ux * radius * (1 + 1e-6), uy * radius * (1 + 1e-6), z]])
        np.testing.assert_allclose(inside, [[0, 0, -VI * (1 + tanh)]], rtol=1e-12)
        np.testing.assert_array_equal(outside, 0.0)
    # between the contracted radius and R it is already zero
    mid = 0.5 * (radius + R)
    np.testing.assert_array_equal(f.velocity([[mid, 0, z]]), 0.0)


def test_speed_along_axis_follows_tanh():
    f = one_rotor()
    s = np.linspace(0.001, 2.0, 50)
    pts = np.column_stack((np.zeros_like(s), np.zeros_like(s), 1.0 - s))
    np.testing.assert_allclose(-f.velocity(pts)[:, 2], VI * (1 + np.tanh(K * s / H)), rtol=1e-12)


def test_zero_at_and_above_rotor_plane():
    f = one_rotor()
    pts = [[0, 0, 1.0], [0, 0, 1.0 + 1e-9], [0, 0, 1.5], [0.05, 0.0, 3.0], [0, 0, 100.0]]
    np.testing.assert_array_equal(f.velocity(pts), 0.0)


def test_sum_over_rotors():
    rng = np.random.default_rng(2)
    hubs = rng.uniform(-0.1, 0.1, size=(3, 3))
    vis = [2.0, 4.0, 5.5]
    axes = [[0, 0, 1], [0.1, 0, 1], [0, -0.2, 1]]
    together = RotorDownwash(hubs=hubs, induced_velocity=vis, axes=axes)
    pts = np.column_stack((rng.uniform(-0.25, 0.25, (4000, 2)), rng.uniform(-1.5, 0.2, 4000)))
    single = sum(
        RotorDownwash(hubs=hubs[i], induced_velocity=vis[i], axes=axes[i]).velocity(pts)
        for i in range(3)
    )
    v = together.velocity(pts)
    np.testing.assert_allclose(v, single, rtol=1e-14, atol=1e-14)
    n_overlap = np.sum(np.linalg.norm(v, axis=1) > 2 * VI * 2)  # in at least two tubes
    assert n_overlap > 50


def test_tilted_axis_rotates_the_field():
    rng = np.random.default_rng(3)
    q = random_rotation(rng)
    hub = np.array([0.3, -0.2, 1.0])
    level = one_rotor(hub=hub)
    tilted = one_rotor(hub=q @ hub, axis=q @ [0, 0, 1.0])
    pts = hub + np.column_stack((rng.uniform(-0.15, 0.15, (3000, 2)), rng.uniform(-1.2, 0.2, 3000)))
    v_level = level.velocity(pts)
    v_tilted = tilted.velocity(pts @ q.T)
    assert np.sum(np.any(v_level != 0, axis=1)) > 500
    np.testing.assert_allclose(v_tilted, v_level @ q.T, rtol=0, atol=1e-12)
    # the wake is along -axis: a point 0.5 m down the tilted axis sees -w n
    n = q @ [0, 0, 1.0]
    w = tilted.velocity([q @ hub - 0.5 * n])[0]
    np.testing.assert_allclose(w, -VI * (1 + math.tanh(K * 0.5 / H)) * n, rtol=1e-12)
    # the vertical below the tilted hub is outside the wake when the tilt is large
    side = one_rotor(hub=[0, 0, 1.0], axis=[1.0, 0, 0])
    np.testing.assert_array_equal(side.velocity([[0, 0, 0.5]]), 0.0)
    np.testing.assert_allclose(
        side.velocity([[-0.5, 0, 1.0]])[0, 0], -VI * (1 + math.tanh(K * 0.5 / H))
    )


def test_owner_masking():
    hubs = [[0, 0, 1.0], [0.05, 0, 1.0], [0, 0.05, 1.0]]
    f = RotorDownwash(hubs=hubs, induced_velocity=[1.0, 2.0, 4.0], owners=[0, 0, -1])
    pts = np.array([[0.02, 0.02, 0.5]] * 4)
    w1 = 1 + math.tanh(K * 0.5 / H)
    params = f.kernel_spec().params
    out = np.zeros((4, 3))
    rotor_downwash_add(params, pts, np.array([-1, 0, 1, 2], np.int64), 0.0, out)
    np.testing.assert_allclose(out[:, 2], -w1 * np.array([7.0, 4.0, 7.0, 7.0]), rtol=1e-14)
    np.testing.assert_array_equal(out[:, :2], 0.0)
    # velocity() passes owners = -1: every rotor acts
    np.testing.assert_allclose(f.velocity(pts[:1])[0, 2], -7.0 * w1, rtol=1e-14)
    # the kernel adds into out
    before = np.full((4, 3), 0.25)
    rotor_downwash_add(params, pts, np.full(4, -1, np.int64), 0.0, before)
    np.testing.assert_allclose(before[:, 2] - 0.25, -7.0 * w1, rtol=1e-14)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_numpy_twin_agrees(seed):
    rng = np.random.default_rng(seed)
    n = 12
    hubs = rng.uniform(-1, 1, size=(n, 3))
    axes = np.column_stack((rng.normal(scale=0.3, size=(n, 2)), np.ones(n)))
    vi = rng.uniform(0, 6, n)
    owners = rng.integers(-1, 4, n)
    radius, k, h = 0.3, rng.uniform(0.5, 2), rng.uniform(0.1, 0.5)
    f = RotorDownwash(hubs=hubs, induced_velocity=vi, axes=axes, owners=owners,
                      rotor_radius=radius, k=k, h=h)  # fmt: skip
    pts = np.column_stack((rng.uniform(-1.3, 1.3, (20_000, 2)), rng.uniform(-3, 1.5, 20_000)))
    point_owners = rng.integers(-1, 4, len(pts))
    out = np.zeros_like(pts)
    rotor_downwash_add(f.kernel_spec().params, pts, point_owners, 0.0, out)
    twin = rotor_downwash_velocity(pts, hubs, axes, vi, owners, radius, k, h, point_owners)
    np.testing.assert_allclose(out, twin, rtol=0, atol=1e-12)
    assert np.mean(np.any(out != 0, axis=1)) > 0.05
    np.testing.assert_allclose(
        f.velocity(pts), rotor_downwash_velocity(pts, hubs, axes, vi, owners, radius, k, h),
        rtol=0, atol=1e-12,
    )  # fmt: skip


@pytest.mark.parametrize("seed", [0, 1])
def test_runs_of_one_owner_give_the_point_by_point_sums(seed):
    """Vehicles' clusters of five points (the fleet's hubs and centres, one owner each) are
    tested against a rotor's tube together first; the sums are those of the points one by one
    (bit for bit) and the twin's, with clusters inside, across and outside the tubes."""
    rng = np.random.default_rng(seed)
    n_rotors, n_vehicles = 16, 400
    hubs = rng.uniform(-0.6, 0.6, size=(n_rotors, 3))
    axes = np.column_stack((rng.normal(scale=0.2, size=(n_rotors, 2)), np.ones(n_rotors)))
    vi = rng.uniform(0, 6, n_rotors)
    owners = rng.integers(-1, 5, n_rotors)
    f = RotorDownwash(hubs=hubs, induced_velocity=vi, axes=axes, owners=owners,
                      rotor_radius=0.2, k=1.0, h=0.2)  # fmt: skip
    params = f.kernel_spec().params
    centres = np.column_stack(
        (rng.uniform(-0.8, 0.8, (n_vehicles, 2)), rng.uniform(-2.0, 0.8, n_vehicles))
    )
    offsets = rng.uniform(-0.2, 0.2, (n_vehicles, 5, 3))
    offsets[:, 4] = 0.0
    pts = (centres[:, None, :] + offsets).reshape(-1, 3)
    point_owners = np.repeat(rng.integers(-1, 5, n_vehicles), 5)
    out = np.zeros_like(pts)
    rotor_downwash_add(params, pts, point_owners, 0.0, out)
    one_by_one = np.zeros_like(pts)
    for i in range(len(pts)):
        rotor_downwash_add(
            params, pts[i : i + 1], point_owners[i : i + 1], 0.0, one_by_one[i : i + 1]
        )
    np.testing.assert_array_equal(out, one_by_one)
    twin = rotor_downwash_velocity(
        pts, hubs, axes / np.linalg.norm(axes, axis=1)[:, None], vi, owners, 0.2, 1.0, 0.2,
        point_owners,
    )  # fmt: skip
    np.testing.assert_allclose(out, twin, rtol=0, atol=1e-12)
    hit = np.any(out != 0, axis=1).reshape(n_vehicles, 5)
    assert 0.05 < hit.mean() < 0.9
    assert np.any(hit.any(axis=1) & ~hit.all(axis=1))  # clusters across a tube's edge


def test_quadrotor_rotor_layout():
    att = (0.1, -0.2, 0.7)
    pos = np.array([1.0, -2.0, 5.0])
    q = RotorDownwash.quadrotor(pos, att, arm_length=0.25, rotor_offset=0.04,
                                induced_velocity=[1, 2, 3, 4], owner=2, k=1.5)  # fmt: skip
    rot = rot321(*att)
    body = np.array([[0.25, 0, -0.04], [-0.25, 0, -0.04], [0, 0.25, -0.04], [0, -0.25, -0.04]])
    np.testing.assert_allclose(q.hubs_array, pos + body @ rot.T, rtol=0, atol=1e-14)
    np.testing.assert_allclose(q.axes_array, np.tile(rot[:, 2], (4, 1)), rtol=0, atol=1e-14)
    assert q.owners == (2, 2, 2, 2) and q.induced_velocity == (1.0, 2.0, 3.0, 4.0)
    assert q.k == 1.5 and q.rotor_radius == 0.127 and q.h == 0.127
    level = RotorDownwash.quadrotor([0, 0, 0])
    np.testing.assert_allclose(
        level.hubs_array, [[0.21, 0, -0.03], [-0.21, 0, -0.03], [0, 0.21, -0.03], [0, -0.21, -0.03]]
    )
    assert level.induced_velocity == (4.0,) * 4 and level.owners == (-1,) * 4
    # beneath a level quadrotor: each rotor's tube, nothing under the centre
    v = level.velocity([[0.21, 0, -1.0], [0, -0.21, -1.0], [0, 0, -1.0]])
    np.testing.assert_allclose(v[:2, 2], -VI * (1 + math.tanh(K * 0.97 / H)), rtol=1e-12)
    np.testing.assert_array_equal(v[2], 0.0)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"hubs": [[0, 0]]}, "RotorDownwash.hubs"),
        ({"hubs": np.zeros((0, 3))}, "RotorDownwash.hubs"),
        ({"hubs": [[0, 0, np.nan]]}, "RotorDownwash.hubs"),
        ({"hubs": [[0, 0, 0]], "rotor_radius": -0.1}, "RotorDownwash.rotor_radius"),
        ({"hubs": [[0, 0, 0]], "rotor_radius": 0.0}, "RotorDownwash.rotor_radius"),
        ({"hubs": [[0, 0, 0]], "induced_velocity": -1.0}, "RotorDownwash.induced_velocity"),
        (
            {"hubs": [[0, 0, 0]] * 2, "induced_velocity": [1.0, -1]},
            "RotorDownwash.induced_velocity",
        ),
        (
            {"hubs": [[0, 0, 0]] * 2, "induced_velocity": [1, 2, 3]},
            "RotorDownwash.induced_velocity",
        ),
        ({"hubs": [[0, 0, 0]] * 2, "axes": [[0, 0, 1]] * 3}, "RotorDownwash.axes"),
        ({"hubs": [[0, 0, 0]], "axes": [0, 0, 0]}, "RotorDownwash.axes"),
        ({"hubs": [[0, 0, 0]], "axes": [0, 1]}, "RotorDownwash.axes"),
        ({"hubs": [[0, 0, 0]] * 2, "owners": [0, 1, 2]}, "RotorDownwash.owners"),
        ({"hubs": [[0, 0, 0]], "owners": -2}, "RotorDownwash.owners"),
        ({"hubs": [[0, 0, 0]], "owners": 0.5}, "RotorDownwash.owners"),
        ({"hubs": [[0, 0, 0]], "k": -1.0}, "RotorDownwash.k"),
        ({"hubs": [[0, 0, 0]], "h": 0.0}, "RotorDownwash.h"),
    ],
)
def test_bad_rotor_config_raises(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        RotorDownwash(**kwargs)


def test_bad_quadrotor_raises():
    with pytest.raises(ValueError, match="position"):
        RotorDownwash.quadrotor([0, 0])
    with pytest.raises(ValueError, match="arm_length"):
        RotorDownwash.quadrotor([0, 0, 0], arm_length=-1)
    with pytest.raises(ValueError, match="RotorDownwash.induced_velocity"):
        RotorDownwash.quadrotor([0, 0, 0], induced_velocity=[1, 2])


# ----------------------------------------------------------------------------- JetDownwash


def test_jet_defaults_and_params():
    j = JetDownwash(source=(1.0, 2.0, 3.0))
    assert (j.W0, j.C, j.rho, j.mu) == (4.0, 0.5, 1.225, 0.16)
    spec = j.kernel_spec()
    assert spec.codes.tolist() == [KIND_JET]
    np.testing.assert_allclose(spec.params, [1, 2, 3, 4.0, 0.5, 0.16 / 1.225], rtol=1e-15)
    assert JetDownwash() == JetDownwash(source=[0, 0, 0])


def test_jet_default_half_width_about_30cm():
    j = JetDownwash()
    v = j.velocity([[0, 0, -1.0], [0.3, 0, -1.0]])[:, 2]
    assert 0.48 < v[1] / v[0] < 0.52
    np.testing.assert_allclose(j.half_width(1.0), 0.3, rtol=0.01)


def test_jet_gaussian_profile():
    j = JetDownwash(source=(0.5, -0.5, 2.0), W0=5.0, C=0.3, mu=0.1)
    nu = 0.1 / 1.225
    for zeta in (0.6, 1.0, 2.5):
        r1, r2 = 0.1, 0.45
        pts = [[0.5 + r1, -0.5, 2.0 - zeta], [0.5, -0.5 + r2, 2.0 - zeta],
               [0.5 - r2 * 0.6, -0.5 - r2 * 0.8, 2.0 - zeta]]  # fmt: skip
        v = j.velocity(pts)
        np.testing.assert_array_equal(v[:, :2], 0.0)
        assert np.all(v[:, 2] < 0)
        expected = math.exp(-5.0 * (r2**2 - r1**2) / (4 * zeta * nu))
        np.testing.assert_allclose(v[1, 2] / v[0, 2], expected, rtol=1e-12)
        np.testing.assert_allclose(v[2, 2], v[1, 2], rtol=1e-12)  # axisymmetric


def test_jet_centreline_decay():
    j = JetDownwash(source=(0, 0, 10.0), W0=4.0, C=0.5)
    zeta = np.array([0.5, 1.0, 2.0, 4.0, 8.0])
    v = j.velocity(np.column_stack((np.zeros(5), np.zeros(5), 10.0 - zeta)))[:, 2]
    np.testing.assert_allclose(-v * zeta, 0.5 * 4.0, rtol=1e-12)


def test_jet_zero_above_and_finite_at_source():
    j = JetDownwash(source=(0, 0, 1.0))
    np.testing.assert_array_equal(j.velocity([[0, 0, 1.0], [0, 0, 1.5], [0.2, 0, 1.0 + 1e-12]]), 0)
    near = j.velocity([[0, 0, 1.0 - 1e-12], [0, 0, 0.8], [0, 0, 1.0 - 0.5]])[:, 2]
    assert np.all(np.isfinite(near))
    np.testing.assert_allclose(near, -4.0, rtol=1e-12)  # capped at W0 for zeta <= C
    # continuous through zeta = C
    a, b = j.velocity([[0.1, 0, 0.5 + 1e-9], [0.1, 0, 0.5 - 1e-9]])[:, 2]
    np.testing.assert_allclose(a, b, rtol=1e-7)


def test_jet_kernel_adds_and_twin_agrees():
    rng = np.random.default_rng(4)
    cfg = {"source": (0.3, -0.1, 1.2), "W0": 6.0, "C": 0.4, "rho": 1.1, "mu": 0.2}
    j = JetDownwash(**cfg)
    pts = np.column_stack((rng.uniform(-2, 2, (5000, 2)), rng.uniform(-4, 2.5, 5000)))
    out = np.full_like(pts, 0.5)
    jet_add(j.kernel_spec().params, pts, np.full(len(pts), -1, np.int64), 0.0, out)
    twin = jet_velocity(pts, **cfg)
    np.testing.assert_allclose(out - 0.5, twin, rtol=0, atol=1e-12)
    np.testing.assert_allclose(j.velocity(pts), twin, rtol=0, atol=1e-12)
    assert np.mean(twin[:, 2] < -0.1) > 0.1


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"source": (0, 0)}, "JetDownwash.source"),
        ({"source": (0, 0, np.inf)}, "JetDownwash.source"),
        ({"W0": -1.0}, "JetDownwash.W0"),
        ({"C": 0.0}, "JetDownwash.C"),
        ({"rho": -1.0}, "JetDownwash.rho"),
        ({"mu": 0.0}, "JetDownwash.mu"),
        ({"mu": "a"}, "JetDownwash.mu"),
    ],
)
def test_bad_jet_config_raises(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        JetDownwash(**kwargs)
