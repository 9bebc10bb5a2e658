"""Plain NumPy twins of ``marl_sampling.estimation.wind_estimator``.

``candidate_fields`` (numba) evaluates one wind model for many parameter blocks at the same points;
its twins below loop over the candidates in Python and evaluate each with the NumPy twins of the
wind models (``tests/twins/airwake.py``, ``tests/twins/downwash.py``), not with the kernels.
``expected_airspeed`` is (2.26) written literally with the twin rotation of (3.5).
"""

from __future__ import annotations

import numpy as np

from tests.twins import airwake as airwake_twin
from tests.twins import downwash as downwash_twin
from tests.twins.quadrotor import rotation


def expected_airspeed(wind, ground_velocity, attitude):
    """(2.26): ``R^T (w - v)`` per row, R = Rz Ry Rx of (3.5)."""
    att = np.atleast_2d(attitude)
    rot = rotation(att[:, 0], att[:, 1], att[:, 2])
    rel = np.atleast_2d(wind) - np.atleast_2d(ground_velocity)
    return np.einsum("nij,ni->nj", rot, rel)


def airwake_candidates(points, vortex_ps, step_height, origin, heading, core):
    """(K, n, 3): the unit-speed wake of each ``(p, s)`` row of ``vortex_ps`` at ``points``."""
    return np.stack(
        [
            airwake_twin.velocity(
                points,
                speed=1.0,
                h=step_height,
                p=p,
                s=s,
                origin=origin,
                heading=heading,
                core=core,
            )  # fmt: skip
            for p, s in vortex_ps
        ]
    )


def downwash_candidates(points, position, attitude, kh, arm_length, rotor_offset, radius):
    """(K, n, 3): the unit-``v_i`` downwash of a quadrotor for each ``(k, h)`` row of ``kh``."""
    rot = rotation(*(np.atleast_1d(a) for a in attitude))[0]
    L, d = arm_length, rotor_offset
    body = np.array([[L, 0.0, -d], [-L, 0.0, -d], [0.0, L, -d], [0.0, -L, -d]])
    hubs = np.asarray(position, np.float64) + body @ rot.T
    axes = np.tile(rot[:, 2], (4, 1))
    return np.stack(
        [
            downwash_twin.rotor_downwash_velocity(points, hubs, axes, 1.0, -1, radius, k, h)
            for k, h in kh
        ]
    )
