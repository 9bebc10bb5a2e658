"""The 6-DOF quadrotor of 3.1.1: equilibria, invariants, symmetry, and the NumPy twin."""

import math

import numpy as np
import pytest

from marl_sampling.dynamics.quadrotor import (
    QuadrotorParams,
    hover_state,
    induced_velocity,
    quadrotor_derivatives,
    rk4_step,
    sample_wind,
)
from marl_sampling.wind.base import WindField
from marl_sampling.wind.turbulence import DrydenGusts
from marl_sampling.wind.uniform import UniformWind
from tests.twins import quadrotor as twin

P = QuadrotorParams()


def random_states(rng, n, speed=3.0, rate=1.0):
    s = np.zeros((n, 12))
    s[:, :3] = rng.normal(size=(n, 3))
    s[:, 3:6] = rng.normal(scale=speed, size=(n, 3))
    s[:, 6:9] = rng.uniform(-1.0, 1.0, (n, 3))
    s[:, 9:12] = rng.normal(scale=rate, size=(n, 3))
    return s


class ShearWind(WindField):
    """A Python-only, spatially varying field (exercises the fallback path)."""

    def velocity(self, points, t=0.0):
        p = np.asarray(points)
        return np.stack([np.sin(p[:, 2]) + 0.1 * t, 0.5 * p[:, 0], np.cos(p[:, 1])], axis=1)


def test_hover_is_an_equilibrium():
    for pos, yaw in [((0, 0, 1), 0.0), ((3.0, -2.0, 7.5), 1.3), ((-1, 4, 0.2), -2.9)]:
        s = hover_state(pos, yaw)[None]
        d = quadrotor_derivatives(s, np.full((1, 4), P.hover_force), None, 0.0, P)
        assert np.abs(d).max() < 1e-12


def test_hover_with_offset_rotors_and_other_params_is_an_equilibrium():
    q = QuadrotorParams(mass=0.8, arm_length=0.15, rotor_offset=-0.04, inertia=(0.01, 0.012, 0.02))
    d = quadrotor_derivatives(hover_state((0, 0, 2)), np.full((1, 4), q.hover_force), None, 0.0, q)
    assert np.abs(d).max() < 1e-12


def rigid_quadrotor(state, forces, params):
    """The standard rigid quadrotor (thrust along b_z, no aerodynamics), written independently."""
    phi, theta, psi = state[6:9]
    c, s = math.cos, math.sin
    thrust_dir = np.array(
        [
            c(phi) * s(theta) * c(psi) + s(phi) * s(psi),
            c(phi) * s(theta) * s(psi) - s(phi) * c(psi),
            c(phi) * c(theta),
        ]
    )
    acc = thrust_dir * forces.sum() / params.mass - np.array([0, 0, params.gravity])
    L, cm = params.arm_length, params.moment_coefficient
    Ix, Iy, Iz = params.inertia
    p, q, r = state[9:12]
    torque = np.array(
        [
            L * (forces[2] - forces[3]),
            L * (forces[1] - forces[0]),
            cm * (forces[0] + forces[1] - forces[2] - forces[3]),
        ]
    )
    wdot = (torque - np.cross([p, q, r], [Ix * p, Iy * q, Iz * r])) / np.array([Ix, Iy, Iz])
    euler = [
        p + s(phi) * math.tan(theta) * q + c(phi) * math.tan(theta) * r,
        c(phi) * q - s(phi) * r,
        (s(phi) * q + c(phi) * r) / c(theta),
    ]
    return np.concatenate([state[3:6], acc, euler, wdot])


def test_reduces_to_rigid_quadrotor_without_wind_or_motion():
    rng = np.random.default_rng(1)
    for _ in range(20):
        s = np.zeros(12)
        s[:3] = rng.normal(size=3)
        s[6:9] = rng.uniform(-1, 1, 3)
        f = rng.uniform(0, 8, 4)
        d = quadrotor_derivatives(s, f[None], None, 0.0, P)[0]
        np.testing.assert_allclose(d, rigid_quadrotor(s, f, P), atol=1e-12)


def test_aerodynamics_change_the_motion_in_wind():
    """The same forces in a 5 m/s wind differ from the rigid model (the test above can fail)."""
    s = hover_state((0, 0, 1))
    f = np.full(4, P.hover_force)
    d = quadrotor_derivatives(s, f[None], UniformWind(5.0, 0.0), 0.0, P)[0]
    rigid = rigid_quadrotor(s, f, P)
    assert d[3] > 0.05  # drag and flapping push downwind (+x)
    assert d[5] > rigid[5] + 0.1  # induced thrust in translation lifts it
    assert abs(d[10]) > 1e-3  # flap-back of the hubs d below G pitches it


def test_torque_free_rotation_conserves_momentum_and_energy():
    q = QuadrotorParams(inertia=(0.03, 0.045, 0.09))
    I = np.asarray(q.inertia)
    s = hover_state((0, 0, 100))
    s[9:12] = (0.4, -0.3, 4.0)
    zero = np.zeros((1, 4))
    state = s[None].copy()

    def invariants(st):
        from tests.twins.quadrotor import rotation

        R = rotation(st[:, 6], st[:, 7], st[:, 8])[0]
        w = st[0, 9:12]
        return R @ (I * w), 0.5 * w @ (I * w)

    H0, E0 = invariants(state)
    swing = 0.0
    for k in range(20000):
        state = rk4_step(state, zero, None, k * 1e-3, 1e-3, q)
        swing = max(swing, np.abs(state[0, 9:11] - s[9:11]).max())
    H1, E1 = invariants(state)
    assert np.linalg.norm(H1 - H0) / np.linalg.norm(H0) < 1e-7
    assert abs(E1 - E0) / E0 < 1e-7
    assert swing > 0.1  # the body rates did precess


def mirror_y(state):
    m = state.copy()
    for i in (1, 4, 6, 8, 9, 11):  # y, ydot, phi, psi, p, r
        m[..., i] = -m[..., i]
    return m


def test_mirror_symmetry_about_the_xz_plane():
    """Reflecting y swaps rotors 3 and 4 and reverses every spin (so c_m -> -c_m)."""
    rng = np.random.default_rng(2)
    mirrored = QuadrotorParams(moment_coefficient=-P.moment_coefficient)
    s = random_states(rng, 30)
    f = rng.uniform(0, 8, (30, 4))
    wind = UniformWind(3.0, 0.7, -0.5)
    wind_m = UniformWind(3.0, -0.7, -0.5)
    d = quadrotor_derivatives(s, f, wind, 0.0, P)
    dm = quadrotor_derivatives(mirror_y(s), f[:, [0, 1, 3, 2]], wind_m, 0.0, mirrored)
    np.testing.assert_allclose(dm, mirror_y(d), atol=1e-11)


@pytest.mark.parametrize(
    "wind",
    [None, UniformWind(3.0, 0.4, -1.0), ShearWind(), UniformWind(2.0, 1.0) + DrydenGusts(seed=3)],
)
def test_kernel_agrees_with_numpy_twin(wind):
    rng = np.random.default_rng(3)
    s = random_states(rng, 64)
    f = rng.uniform(0, 9, (64, 4))
    fn = None if wind is None else wind.velocity
    d = quadrotor_derivatives(s, f, wind, 1.7, P)
    np.testing.assert_allclose(d, twin.derivatives(s, f, fn, 1.7, P), rtol=1e-10, atol=1e-10)
    r = rk4_step(s, f, wind, 1.7, 0.01, P)
    np.testing.assert_allclose(r, twin.rk4(s, f, fn, 1.7, 0.01, P), rtol=1e-10, atol=1e-10)


def test_wind_is_sampled_at_the_hubs():
    s = hover_state((1.0, 2.0, 3.0), yaw=0.5)
    s[6:8] = (0.2, -0.1)
    w = sample_wind(s, ShearWind(), 0.0, P)[0]
    pts = twin.sample_points(s[None], P)[0]
    np.testing.assert_allclose(w, ShearWind().velocity(pts), atol=1e-14)


# ------------------------------------------------------------------ induced velocity (3.2)


def test_induced_velocity_solves_momentum_theory():
    vh = P.hover_induced_velocity
    for mu in (0.0, 0.5, 3.0, 12.0):
        for climb in (0.0, 0.7, 4.0, 15.0):
            v = induced_velocity(vh, mu, climb)
            assert v > 0
            assert abs(v * v * ((v + climb) ** 2 + mu * mu) - vh**4) < 1e-10 * vh**4
            roots = np.roots([1.0, 2 * climb, climb**2 + mu**2, 0.0, -(vh**4)])
            real = roots[(abs(roots.imag) < 1e-9) & (roots.real > 0)].real
            assert len(real) == 1 and abs(real[0] - v) < 1e-9


def _newton_from_the_axial_root(vh, mu, climb):
    """The solve of (3.2) as it was before the level-flight start: Newton from the axial root
    alone (plain Python)."""
    vc = max(climb, 0.0)
    v = -0.5 * vc + math.sqrt(0.25 * vc * vc + vh * vh)
    for _ in range(200):
        a = v + vc
        step = (v * v * (a * a + mu * mu) - vh**4) / (2 * v * (a * a + mu * mu) + 2 * v * v * a)
        v -= step
        if abs(step) <= 1e-15 * v:
            break
    return v


def test_induced_velocity_started_at_level_flight_agrees_with_the_axial_start():
    """The start at the smaller of the axial and level-flight roots (both upper bounds) gives
    the root of the solve from the axial root to a few ulps, over hover to fast forward flight
    and climb."""
    vh = P.hover_induced_velocity
    rng = np.random.default_rng(0)
    mus = np.concatenate([[1e-9, 0.01], rng.uniform(0, 3, 200), rng.uniform(0, 40, 200)])
    climbs = np.concatenate([[0.0, 1e-12, -1.0], rng.uniform(0, 0.5, 200), rng.uniform(0, 30, 200)])
    worst = 0.0
    for mu, climb in zip(mus, climbs):
        v = induced_velocity(vh, mu, climb)
        want = _newton_from_the_axial_root(vh, mu, climb)
        worst = max(worst, abs(v - want) / want)
    assert worst <= 1e-15
    # at V_c = 0 the level-flight start is the root: the closed form of the quadratic in v^2
    for mu in (0.3, 2.0, 9.0):
        level = math.sqrt((math.sqrt(mu**4 + 4 * vh**4) - mu**2) / 2)
        assert induced_velocity(vh, mu, 0.0) == pytest.approx(level, rel=1e-15)


def test_induced_velocity_in_hover_translation_climb_and_descent():
    vh = P.hover_induced_velocity
    assert induced_velocity(vh, 0.0, 0.0) == pytest.approx(vh, rel=1e-14)
    assert induced_velocity(vh, 5.0, 0.0) < vh  # translation lowers it
    assert induced_velocity(vh, 0.0, 3.0) < vh  # so does climb
    # descent (VRS and windmill): held at the level-flight value, continuous at zero
    for mu in (0.0, 2.0):
        level = induced_velocity(vh, mu, 0.0)
        for climb in (-1e-9, -0.5 * vh, -1.5 * vh, -3 * vh, -50.0):
            assert induced_velocity(vh, mu, climb) == pytest.approx(level, rel=1e-12)
        assert abs(induced_velocity(vh, mu, 1e-7) - level) < 1e-6


def test_thrust_falls_in_climb_and_rises_in_translation():
    """The text's two statements about (3.2)–(3.3), through the full model (no drag, no flap)."""
    q = QuadrotorParams(drag_coefficient=0.0, flap_constant=0.0)
    f = np.full((1, 4), q.hover_force)
    base = hover_state((0, 0, 1))
    climbing = base.copy()
    climbing[5] = 2.0
    translating = base.copy()
    translating[3] = 4.0
    descending = base.copy()
    descending[5] = -4.0  # through the vortex-ring region: finite, thrust as in hover
    zdd = [
        quadrotor_derivatives(s, f, None, 0.0, q)[0, 5] for s in (climbing, translating, descending)
    ]
    assert zdd[0] < -0.5
    assert zdd[1] > 0.1
    assert abs(zdd[2]) < 1e-12


def test_flapping_tilts_thrust_along_the_relative_wind():
    """Air moving along +x relative to a level rotor tilts its thrust towards +x (3.1)."""
    q = QuadrotorParams(drag_coefficient=0.0, rotor_offset=0.0)
    d = quadrotor_derivatives(
        hover_state((0, 0, 1)), np.full((1, 4), q.hover_force), UniformWind(4.0, 0.0), 0.0, q
    )[0]
    alpha = q.flap_constant * 4.0
    eta_total = d[5] + q.gravity  # vertical: eta cos(alpha) F_total / m
    assert d[3] == pytest.approx(eta_total * math.tan(alpha), rel=1e-9)
    assert d[4] == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------------ bad input


def test_bad_input_raises_value_error():
    s = hover_state()[None]
    f = np.full((1, 4), P.hover_force)
    with pytest.raises(ValueError, match="state must have shape"):
        quadrotor_derivatives(np.zeros((1, 11)), f, None, 0.0, P)
    with pytest.raises(ValueError, match="rotor_forces must have shape"):
        quadrotor_derivatives(s, np.zeros((1, 3)), None, 0.0, P)
    with pytest.raises(ValueError, match="rows for"):
        quadrotor_derivatives(np.repeat(s, 2, 0), f, None, 0.0, P)
    bad = s.copy()
    bad[0, 4] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        quadrotor_derivatives(bad, f, None, 0.0, P)
    with pytest.raises(ValueError, match="non-finite"):
        rk4_step(s, np.full((1, 4), np.inf), None, 0.0, 0.01, P)
    flipped = s.copy()
    flipped[0, 7] = math.pi / 2
    with pytest.raises(ValueError, match="singular"):
        quadrotor_derivatives(flipped, f, None, 0.0, P)
    with pytest.raises(ValueError, match="dt must be positive"):
        rk4_step(s, f, None, 0.0, -0.01, P)

    class NanWind(WindField):
        def velocity(self, points, t=0.0):
            return np.full((len(points), 3), np.nan)

    with pytest.raises(ValueError, match="NanWind returned a non-finite"):
        quadrotor_derivatives(s, f, NanWind(), 0.0, P)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"mass": -1.0}, "mass"),
        ({"rotor_radius": 0.0}, "rotor_radius"),
        ({"inertia": (0.1, -0.1, 0.2)}, "inertia"),
        ({"inertia": (0.1, 0.2)}, "inertia"),
        ({"force_max": 1.0}, "force_max"),
        ({"drag_coefficient": -0.1}, "drag_coefficient"),
        ({"mass": float("nan")}, "mass"),
    ],
)
def test_bad_params_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        QuadrotorParams(**kwargs)


def test_the_time_only_rk4_steps_as_the_general_one():
    """``rk4_time_only`` (stages and wind inlined, point-dependent kinds left out) gives the bits
    of ``rk4_into`` in a uniform wind with gusts, with and without the gust table, and both keep
    the same gust memo."""
    from marl_sampling.dynamics.quadrotor import (
        rk4_into,
        rk4_time_only,
        rk4_workspace,
        vehicle_owners,
    )
    from marl_sampling.wind.base import spec_of
    from marl_sampling.wind.kernel import new_memo
    from marl_sampling.wind.turbulence import gust_table, no_gust_table

    rng = np.random.default_rng(11)
    n = 3
    spec = spec_of(UniformWind(2.0, 1.0) + DrydenGusts(seed=4, sigma=1.5))
    block = spec.params[spec.offsets[1] : spec.offsets[2]]
    for gusts in (no_gust_table(), gust_table(block, 0.02, 0.005, 4, 10)):
        state = random_states(rng, n, speed=1.0, rate=0.3)
        forces = rng.uniform(2.0, 6.0, (n, 4))
        outs, memos = [], []
        for kernel in (rk4_into, rk4_time_only):
            memo, out = new_memo(spec.codes.size), np.empty((n, 12))
            for k in range(8):  # the memo carries over from step to step
                t = k * 0.005
                kernel(state, forces, spec.codes, spec.offsets, spec.params, vehicle_owners(n), t,
                       0.005, P.as_array(), rk4_workspace(n), memo, gusts, out)  # fmt: skip
            outs.append(out)
            memos.append(memo)
        assert outs[0].tobytes() == outs[1].tobytes()
        # the gust's row of the memos (the uniform wind's row is never written)
        assert memos[0][1].tobytes() == memos[1][1].tobytes()
        assert not np.array_equal(outs[0], state)


def test_upset_names_what_left_the_model():
    from marl_sampling.dynamics.quadrotor import UPSET_FLIP, UPSET_NON_FINITE, UPSET_NONE, upset

    s = hover_state((0.0, 0.0, 1.0))
    assert upset(s) == UPSET_NONE
    for a, value, code in ((7, 0.5 * math.pi, UPSET_FLIP), (6, -2.0, UPSET_FLIP),
                           (3, math.nan, UPSET_NON_FINITE), (11, math.inf, UPSET_NON_FINITE),
                           (7, 0.5 * math.pi - 1e-9, UPSET_NONE)):  # fmt: skip
        x = s.copy()
        x[a] = value
        assert upset(x) == code, (a, value)
