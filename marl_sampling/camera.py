"""Downward camera of chapter 4: footprints, detections with P_d, false alarms with P_f (4.2.1).

The footprint of a vehicle at altitude z with a camera of half field-of-view angle a is a disc of
radius z tan(a) on the ground. Its centre is below the vehicle in kinematic mode; with an
attitude (quadrotor mode) it is where the camera axis -b_z meets the ground, so it moves with
roll and pitch (the radius keeps the level value: the tilt's stretching of the footprint is not
modelled). Each frame, every target inside a footprint is reported with probability P_d at its
position plus Gaussian bounding-box noise, and each vehicle reports a false alarm with
probability P_f at a uniform place in its footprint. The reports' sensor responses z come from
``estimation.lrt.sensor_responses`` under the env's ``sensor_model`` (4.2.1 as printed, or
the signal-detection reading of (4.1)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass
class Frame:
    """One frame of every vehicle's camera.

    det_xy (K, 2) m reported positions; det_owner (K,) reporting vehicle; det_target (K,) index of
    the true target, -1 for a false alarm.
    """

    det_xy: np.ndarray
    det_owner: np.ndarray
    det_target: np.ndarray

    @property
    def is_true(self) -> np.ndarray:
        return self.det_target >= 0


def footprints(positions, fov_half_angle: float, attitudes=None):
    """Footprint centres (..., N, 2) m and radii (..., N) m of downward cameras at ``positions``
    (..., N, 3) m, the camera along the body z axis where ``attitudes`` (..., N, 3) rad are given
    (a batched env passes its (B, N, 3) arrays: the same arithmetic element by element)."""
    pos = np.asarray(positions, dtype=np.float64)
    height = np.maximum(pos[..., 2], 0.0)
    radii = height * math.tan(fov_half_angle)
    centres = pos[..., :2].copy()
    if attitudes is not None:
        att = np.asarray(attitudes, dtype=np.float64)
        phi, theta, psi = att[..., 0], att[..., 1], att[..., 2]
        # the body z axis in the inertial frame, third column of (3.5)
        bx = np.cos(phi) * np.sin(theta) * np.cos(psi) + np.sin(phi) * np.sin(psi)
        by = np.cos(phi) * np.sin(theta) * np.sin(psi) - np.sin(phi) * np.cos(psi)
        bz = np.maximum(np.cos(phi) * np.cos(theta), 1e-3)
        centres[..., 0] -= height * bx / bz
        centres[..., 1] -= height * by / bz
    return centres, radii


@njit(cache=True)
def _frame(centres, radii, targets, u, noise, p_d, p_f, xy, owner, target):
    """Fill the report arrays from pre-drawn uniforms u (n m + 3 n) and normals (n, m, 2)."""
    n, m = centres.shape[0], targets.shape[0]
    k = 0
    for j in range(n):  # true targets, each seen with P_d
        r2 = radii[j] * radii[j]
        for t in range(m):
            dx = targets[t, 0] - centres[j, 0]
            dy = targets[t, 1] - centres[j, 1]
            if dx * dx + dy * dy <= r2 and u[j * m + t] < p_d:
                xy[k, 0] = targets[t, 0] + noise[j, t, 0]
                xy[k, 1] = targets[t, 1] + noise[j, t, 1]
                owner[k] = j
                target[k] = t
                k += 1
    base = n * m
    for j in range(n):  # one false alarm with P_f, uniform in the footprint
        if u[base + j] < p_f:
            r = math.sqrt(u[base + n + j]) * radii[j]
            a = 2.0 * math.pi * u[base + 2 * n + j]
            xy[k, 0] = centres[j, 0] + r * math.cos(a)
            xy[k, 1] = centres[j, 1] + r * math.sin(a)
            owner[k] = j
            target[k] = -1
            k += 1
    return k


@njit(cache=True)
def frames_batch(centres, radii, targets, u, noise, p_d, p_f, xy, owner, target, n_true, n_false):
    """``_frame`` for each of B copies: centres (B, N, 2), radii (B, N), targets (B, M, 2),
    uniforms u (B, N M + 3 N), normals noise (B, N, M, 2); reports into xy (B, N M + N, 2),
    owner, target (B, N M + N); the numbers of true and false reports into n_true, n_false (B,)."""
    for b in range(centres.shape[0]):
        k = _frame(
            centres[b], radii[b], targets[b], u[b], noise[b], p_d, p_f, xy[b], owner[b], target[b]
        )
        t = 0
        for d in range(k):
            if target[b, d] >= 0:
                t += 1
        n_true[b] = t
        n_false[b] = k - t


def observe(
    centres, radii, targets_xy, p_d: float, p_f: float, bbox_noise: float, rng: np.random.Generator
) -> Frame:
    """Simulate one frame of every camera (fixed-size draws: same seed, same frame)."""
    centres = np.ascontiguousarray(centres, dtype=np.float64)
    radii = np.ascontiguousarray(radii, dtype=np.float64)
    targets = np.ascontiguousarray(targets_xy, dtype=np.float64).reshape(-1, 2)
    n, m = len(centres), len(targets)
    u = rng.random(n * m + 3 * n)
    noise = rng.normal(0.0, bbox_noise, (n, m, 2)) if bbox_noise > 0 else np.zeros((n, m, 2))
    size = n * m + n
    xy = np.empty((size, 2))
    owner = np.empty(size, np.int64)
    target = np.empty(size, np.int64)
    k = _frame(centres, radii, targets, u, noise, p_d, p_f, xy, owner, target)
    return Frame(det_xy=xy[:k], det_owner=owner[:k], det_target=target[:k])
