"""The fleet layer: kinematic and quadrotor modes, mutual downwash, crashes, bad input."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from marl_sampling.fleet import Fleet, FleetConfig, config_with_overrides
from marl_sampling.wind.airwake import ShipAirwake
from marl_sampling.wind.base import WindField
from marl_sampling.wind.turbulence import DrydenGusts
from marl_sampling.wind.uniform import UniformWind


def test_kinematic_moves_at_the_saturated_command():
    fleet = Fleet(FleetConfig(n_vehicles=3, max_speed=0.3, altitude=1.5))
    fleet.reset([[0, 0], [1, 1], [-1, 2]])
    fleet.advance([[0.1, 0.0], [3.0, 4.0], [0.0, 0.0]], dt=0.5)
    np.testing.assert_allclose(fleet.xy, [[0.05, 0.0], [1.09, 1.12], [-1.0, 2.0]], atol=1e-12)
    np.testing.assert_allclose(fleet.positions[:, 2], 1.5)
    assert np.linalg.norm(fleet.velocities[1, :2]) == pytest.approx(0.3)
    assert fleet.time == pytest.approx(0.5)
    assert not fleet.crashed.any()


def test_quadrotor_mode_tracks_velocity_in_wind_and_gusts():
    wind = UniformWind(2.0, 1.0) + DrydenGusts(sigma=0.3, seed=1)
    fleet = Fleet(FleetConfig(n_vehicles=4, dynamics="quadrotor", max_speed=1.0, wind=wind))
    fleet.reset(np.array([[0, 0], [3, 0], [0, 3], [3, 3]], float))
    cmd = np.array([[0.5, 0.0], [0.0, 0.5], [-0.3, 0.3], [0.0, 0.0]])
    for _ in range(100):
        fleet.advance(cmd, dt=0.05)
    assert not fleet.crashed.any()
    np.testing.assert_allclose(fleet.velocities[:, :2], cmd, atol=0.08)
    np.testing.assert_allclose(fleet.positions[:, 2], 1.0, atol=0.05)
    assert np.abs(fleet.wind[:, 0]).min() > 0.5  # the reported wind includes the 2 m/s mean


def test_kinematic_and_quadrotor_modes_agree_on_the_path():
    """The 6-DOF fleet follows the kinematic one to within the controller's lag."""
    paths = {}
    for mode in ("kinematic", "quadrotor"):
        fleet = Fleet(FleetConfig(n_vehicles=1, dynamics=mode, max_speed=0.5))
        fleet.reset([[0.0, 0.0]])
        for k in range(200):
            fleet.advance([[0.4 * np.cos(0.02 * k), 0.4 * np.sin(0.02 * k)]], dt=0.05)
        paths[mode] = fleet.xy[0]
    assert np.linalg.norm(paths["kinematic"] - paths["quadrotor"]) < 0.25


def hover_pair(compensation, mutual_downwash=True, seconds=4.0):
    """Vehicle 0 hovers 1 m above vehicle 1; returns the lower one's altitude history."""
    fleet = Fleet(
        FleetConfig(
            n_vehicles=2,
            dynamics="quadrotor",
            compensation=compensation,
            mutual_downwash=mutual_downwash,
        )
    )
    fleet.reset([[0.0, 0.0, 3.0], [0.15, 0.0, 2.0]])
    z = []
    for _ in range(int(seconds / 0.05)):
        fleet.advance(np.zeros((2, 2)), dt=0.05, altitude=[3.0, 2.0])
        z.append(fleet.positions[1, 2])
    return np.array(z), fleet


def test_mutual_downwash_pushes_the_lower_vehicle_down():
    free, f0 = hover_pair("nominal", mutual_downwash=False)
    pushed, f1 = hover_pair("nominal")
    assert abs(free - 2.0).max() < 0.01
    assert pushed.min() < 1.9  # the sharp descent of the uncompensated vehicle (3.1.4)
    assert abs(f1.positions[0, 2] - 3.0) < 0.05  # the upper one is not in its own wake


def test_compensation_with_the_true_wake_limits_the_descent():
    nominal, _ = hover_pair("nominal")
    oracle, fleet = hover_pair("oracle")
    assert 2.0 - oracle.min() < 0.5 * (2.0 - nominal.min())
    assert not fleet.crashed.any()


def test_a_flip_is_reported_as_a_crash_and_nothing_is_nan():
    wind = ShipAirwake(speed=60.0) + DrydenGusts(sigma=15.0, seed=2)  # far beyond the vehicle
    fleet = Fleet(FleetConfig(n_vehicles=3, dynamics="quadrotor", altitude=1.5, wind=wind))
    fleet.reset([[0.5, 0.0], [2.0, 0.0], [1.0, 1.0]])
    for _ in range(100):
        fleet.advance(np.zeros((3, 2)), dt=0.05)
        assert np.all(np.isfinite(fleet.state))
        assert np.all(np.isfinite(fleet.wind))
    assert fleet.crashed.all()
    assert np.all(fleet.velocities[fleet.crashed] == 0.0)


def test_hitting_the_ground_is_a_crash():
    fleet = Fleet(FleetConfig(n_vehicles=2, dynamics="quadrotor", altitude=1.0))
    fleet.reset([[0.0, 0.0], [5.0, 0.0]])
    for _ in range(80):
        fleet.advance(np.zeros((2, 2)), dt=0.05, altitude=[-2.0, 1.0])
    assert fleet.crashed.tolist() == [True, False]
    frozen = fleet.positions[0].copy()
    fleet.advance(np.ones((2, 2)), dt=0.05)
    np.testing.assert_array_equal(fleet.positions[0], frozen)


def test_collisions_are_reported():
    fleet = Fleet(FleetConfig(n_vehicles=3, safety_distance=0.3))
    fleet.reset([[0.0, 0.0], [0.2, 0.0], [2.0, 0.0]])
    assert fleet.collisions() == [(0, 1)]


def test_same_commands_same_trajectory():
    def run():
        wind = UniformWind(1.0, 0.3) + DrydenGusts(seed=5)
        fleet = Fleet(FleetConfig(n_vehicles=3, dynamics="quadrotor", wind=wind))
        fleet.reset([[0, 0], [1, 0], [0, 1]])
        rng = np.random.default_rng(4)
        for _ in range(30):
            fleet.advance(rng.uniform(-0.3, 0.3, (3, 2)), dt=0.03)
        return fleet.state.copy()

    np.testing.assert_array_equal(run(), run())


class PythonWind(WindField):
    def velocity(self, points, t=0.0):
        return np.zeros((len(points), 3))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_vehicles": 0}, "n_vehicles"),
        ({"dynamics": "helicopter"}, "dynamics"),
        ({"max_speed": -1.0}, "max_speed"),
        ({"compensation": "magic"}, "compensation"),
        ({"dynamics": "quadrotor", "altitude": -1.0}, "altitude"),
        ({"dynamics": "quadrotor", "wind": PythonWind()}, "kernel_spec"),
        ({"physics_dt": 0.0}, "physics_dt"),
    ],
)
def test_bad_config_raises_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FleetConfig(**kwargs)


def test_bad_commands_raise():
    fleet = Fleet(FleetConfig(n_vehicles=2))
    with pytest.raises(ValueError, match="velocity_commands must have shape"):
        fleet.advance(np.zeros((3, 2)), dt=0.1)
    with pytest.raises(ValueError, match="non-finite"):
        fleet.advance([[np.nan, 0], [0, 0]], dt=0.1)
    with pytest.raises(ValueError, match="dt"):
        fleet.advance(np.zeros((2, 2)), dt=-1)
    with pytest.raises(ValueError, match="positions"):
        fleet.reset(np.zeros((2, 4)))


def test_the_core_never_imports_torch():
    """Every module of the library but ``marl_sampling.integrations`` (whose job is to adapt the
    learning frameworks, docs/ARCHITECTURE.md) imports without torch."""
    code = (
        "import sys, importlib, pkgutil, marl_sampling\n"
        "for m in pkgutil.walk_packages(marl_sampling.__path__, 'marl_sampling.'):\n"
        "    if not m.name.startswith('marl_sampling.integrations'):\n"
        "        importlib.import_module(m.name)\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_fleet_overrides_are_checked_by_name():
    """Unknown or duplicated keys were TypeErrors, ``quadrotor=None`` an AttributeError."""
    env = dict(n_vehicles=2, max_speed=0.5)
    assert config_with_overrides({"physics_dt": 0.01}, **env).physics_dt == 0.01
    cases = [
        ({"bogus": 1}, "unknown FleetConfig field"),
        ({"n_vehicles": 3}, "may not set"),
        ({"wind": None}, "may not set"),
        (None, "must be a dict"),
        ({"quadrotor": None}, "quadrotor must be a QuadrotorParams"),
        ({"physics_dt": -1.0}, "physics_dt must be positive"),
    ]
    for overrides, match in cases:
        with pytest.raises(ValueError, match=f"fleet_overrides.*{match}"):
            config_with_overrides(overrides, reserved=("wind",), **env)
    with pytest.raises(ValueError, match="gains must be an FLGains"):
        FleetConfig(gains="x")
    with pytest.raises(ValueError, match="mutual_downwash must be True or False"):
        FleetConfig(mutual_downwash="no")


def test_fleet_stack_advances_each_copy_as_its_own_fleet_would():
    """``FleetStack.advance``: B copies in one call, each bit for bit ``Fleet.advance`` of a
    fleet of its own (gusts drawn per copy, mutual downwash); the caller's commands untouched."""
    from marl_sampling.fleet import FleetStack

    B, N = 3, 3
    base = FleetConfig(n_vehicles=N, dynamics="quadrotor", mutual_downwash=True)
    stack = FleetStack(dataclasses.replace(base, wind=DrydenGusts()), B)
    alone = []
    for b in range(B):
        cfg = dataclasses.replace(base, wind=DrydenGusts.from_rng(np.random.default_rng(b)))
        start = np.column_stack((np.arange(N) * 1.5, np.full(N, b * 0.5)))
        stack.start(b, cfg).reset(start)
        alone.append(Fleet(cfg))
        alone[-1].reset(start)
    cmd = np.random.default_rng(9).uniform(-3, 3, (4, B, N, 2))
    for k in range(4):
        given = cmd[k].copy()
        times = stack.advance(given, 0.03)
        assert given.tobytes() == cmd[k].tobytes()
        for b, fleet in enumerate(alone):
            fleet.advance(cmd[k, b], 0.03)
            assert stack.vehicles[b].tobytes() == fleet.state.tobytes(), (k, b)
            assert stack.fleets[b].wind.tobytes() == fleet.wind.tobytes(), (k, b)
            assert times[b] == fleet.time == stack.fleets[b].time
    assert np.abs(stack.vehicles[:, :, 3:5]).max() > 1e-3  # they moved
    with pytest.raises(ValueError, match="quadrotor"):
        FleetStack(FleetConfig(n_vehicles=2), 2)
