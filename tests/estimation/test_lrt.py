"""The likelihood-ratio tracker of 4.2: (4.1)–(4.4), responses, update, predict, declaration."""

import math

import numpy as np
import pytest
from scipy.stats import norm

from marl_sampling.estimation.lrt import (
    SENSOR_MODELS,
    LikelihoodRatioTracker,
    expected_information_gain,
    footprint_masses,
    footprint_update,
    log_likelihood_ratio,
    sensitivity,
    sensor_responses,
    z_transform,
)
from tests.twins import lrt as twin


def test_sensitivity_of_the_text():
    assert sensitivity(0.95, 0.10) == pytest.approx(2.926, abs=5e-4)  # "m = 2.92" in 4.2.1
    assert z_transform(0.5) == pytest.approx(0.0)
    assert z_transform(0.975) == pytest.approx(1.95996, abs=1e-5)
    for bad in [(0.1, 0.1), (0.1, 0.5), (1.0, 0.1), (0.9, 0.0)]:
        with pytest.raises(ValueError, match="P_f"):
            sensitivity(*bad)


def test_log_likelihood_ratio_is_the_gaussian_ratio():
    m = sensitivity(0.95, 0.10)
    z = np.linspace(-4, 6, 41)
    direct = norm.logpdf(z, loc=m) - norm.logpdf(z)  # (4.2)–(4.3) into (2.3)
    np.testing.assert_allclose(log_likelihood_ratio(z, m), direct, atol=1e-12)


def test_sensor_responses_are_the_truncated_normals():
    m, p_f = sensitivity(0.95, 0.10), 0.10
    c = -z_transform(p_f)
    rng = np.random.default_rng(0)
    hit, false, miss = sensor_responses(rng, p_f, m, 200_000, 200_000, 200_000)
    assert hit.min() > c and false.min() > c and miss.max() < c
    # means of the truncated normals
    assert miss.mean() == pytest.approx(-norm.pdf(c) / norm.cdf(c), abs=0.01)
    assert false.mean() == pytest.approx(norm.pdf(c) / norm.sf(c), abs=0.01)
    assert hit.mean() == pytest.approx(m + norm.pdf(c - m) / norm.sf(c - m), abs=0.01)


def mean_updates(z_by_kind, m):
    """Mean (4.4) update m (z - m / 2) per frame of each kind of response, before 1 / N."""
    return np.array([log_likelihood_ratio(z, m).mean() for z in z_by_kind])


def test_text_sensor_model_updates_by_m_squared_over_two_whatever_the_report():
    """4.2.1: z = m + w for every reported box, true or false, and z = w for the rest of the
    footprint, so the mean updates are +m^2/2, +m^2/2 and -m^2/2 (4.28 for 0.95 / 0.10). The
    update's standard deviation is m (w is unit normal), so 5 standard errors are 5 m / sqrt(n);
    the default model's means (4.60, 0.85, -4.85) lie outside that band."""
    m, p_f, n = sensitivity(0.95, 0.10), 0.10, 200_000
    expect = np.array([0.5, 0.5, -0.5]) * m * m
    tol = 5 * m / math.sqrt(n)
    text = mean_updates(sensor_responses(np.random.default_rng(4), p_f, m, n, n, n, "text"), m)
    np.testing.assert_allclose(text, expect, rtol=0, atol=tol)
    assert expect[0] == pytest.approx(4.28, abs=0.005)
    conditioned = mean_updates(sensor_responses(np.random.default_rng(4), p_f, m, n, n, n), m)
    assert np.all(np.abs(conditioned - expect) > 5 * tol)
    np.testing.assert_allclose(conditioned, [4.60, 0.85, -4.85], atol=0.01)
    assert SENSOR_MODELS[0] == "report_conditioned"  # the default, that of existing episodes


def test_text_sensor_model_no_report_raises_a_cell_in_seven_percent_of_frames():
    """A no-report response w raises its cells when w > m / 2: probability 1 - Phi(m / 2) =
    0.0717 under the text's model (binomial tolerance, 5 standard errors), never under the
    default one (P_d + P_f > 1)."""
    m, p_f, n = sensitivity(0.95, 0.10), 0.10, 200_000
    p = norm.sf(m / 2)
    _, _, miss = sensor_responses(np.random.default_rng(5), p_f, m, 0, 0, n, "text")
    assert (miss > m / 2).mean() == pytest.approx(p, abs=5 * math.sqrt(p * (1 - p) / n))
    _, _, miss = sensor_responses(np.random.default_rng(5), p_f, m, 0, 0, n)
    assert not np.any(miss > m / 2)


def test_an_unknown_sensor_model_is_refused_by_name():
    m = sensitivity(0.95, 0.10)
    with pytest.raises(ValueError, match="sensor_model.*'binary'"):
        sensor_responses(np.random.default_rng(0), 0.1, m, 1, 1, 1, "binary")


def random_frame(rng, n_vehicles=6, n_det=5, half=5.0):
    centres = rng.uniform(-half, half, (n_vehicles, 2))
    radii = rng.uniform(0.4, 1.2, n_vehicles)
    owner = rng.integers(0, n_vehicles, n_det)
    det = centres[owner] + rng.normal(0, 0.3, (n_det, 2))
    return centres, radii, det, owner.astype(np.int64)


def test_footprint_update_matches_the_numpy_twin():
    rng = np.random.default_rng(1)
    m = sensitivity(0.95, 0.10)
    for _ in range(20):
        centres, radii, det, owner = random_frame(rng)
        z_det = rng.normal(m, 1, len(det))
        z_miss = rng.normal(0, 1, len(centres))
        P0 = rng.normal(0, 1, (50, 50))
        P = P0.copy()
        seen = np.zeros(P.shape, bool)
        footprint_update(
            P, -5.0, -5.0, 0.2, centres, radii, det, owner, z_det, z_miss, m, 0.1, 0.5, seen
        )
        expect = twin.footprint_update(
            P0, -5.0, -5.0, 0.2, centres, radii, det, owner, z_det, z_miss, m, 0.1, 0.5
        )
        np.testing.assert_allclose(P, expect, atol=1e-12)
        assert seen.sum() > 0


def test_footprint_update_of_frames_without_reports_is_numpys_bit_for_bit():
    """The kernel's path for a vehicle without reports (its footprint's cells, no branches)
    adds each footprint's update to exactly the cells whose centre lies in its disc, vehicle
    after vehicle, as NumPy's masked additions do, and marks those cells seen."""
    rng = np.random.default_rng(11)
    m = sensitivity(0.95, 0.10)
    X, Y = np.meshgrid(
        -5.0 + (np.arange(50) + 0.5) * 0.2, -5.0 + (np.arange(50) + 0.5) * 0.2, indexing="ij"
    )
    for _ in range(20):
        centres, radii, _, _ = random_frame(rng)
        centres[:3] = centres[3]  # overlapping footprints: the order of additions shows
        z_miss = rng.normal(0, 1, len(centres))
        P0 = rng.normal(0, 1, (50, 50))
        P, seen = P0.copy(), np.zeros((50, 50), bool)
        no_reports = (np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0))
        footprint_update(
            P,
            -5.0,
            -5.0,
            0.2,
            centres,
            radii,
            *no_reports[:2],
            no_reports[2],
            z_miss,
            m,
            0.1,
            0.5,
            seen,
        )
        want, mask = P0.copy(), np.zeros((50, 50), bool)
        for (cx, cy), r, z in zip(centres, radii, z_miss):
            ex, ey = X - cx, Y - cy
            inside = ex * ex + ey * ey <= r * r
            want = np.where(inside, want + 0.1 * m * (z - 0.5 * m), want)
            mask |= inside
        assert np.array_equal(P, want) and np.array_equal(seen, mask) and mask.any()


def _frames_without_detections(model, n=50):
    """(before, after) maps of n frames of six footprints with no report (seeded)."""
    rng = np.random.default_rng(2)
    tr = LikelihoodRatioTracker(n_vehicles=6)
    for _ in range(n):
        centres, radii, _, _ = random_frame(rng)
        _, _, z_miss = sensor_responses(rng, tr.p_f, tr.m, 0, 0, len(centres), model)
        before = tr.P.copy()
        no_reports = (np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0))
        tr.update(centres, radii, *no_reports, z_miss, normalise=False)
        yield before, tr.P.copy()


def test_a_frame_without_detections_never_raises_a_cell():
    for before, after in _frames_without_detections("report_conditioned"):
        assert np.all(after <= before)
        assert np.any(after < before)


def test_under_the_text_model_a_frame_without_detections_can_raise_a_cell():
    frames = _frames_without_detections("text")
    raised = sum(int(np.any(after > before)) for before, after in frames)
    # 6 footprints a frame, each raised with probability 0.072: about 18 of 50 frames
    assert 5 <= raised <= 40


def test_update_is_invariant_to_the_order_of_vehicles():
    rng = np.random.default_rng(3)
    centres, radii, det, owner = random_frame(rng)
    z_det, z_miss = rng.normal(3, 1, len(det)), rng.normal(0, 1, len(centres))
    perm = rng.permutation(len(centres))
    inv = np.argsort(perm)
    a, b = LikelihoodRatioTracker(n_vehicles=6), LikelihoodRatioTracker(n_vehicles=6)
    a.update(centres, radii, det, owner, z_det, z_miss)
    b.update(centres[perm], radii[perm], det, inv[owner], z_det, z_miss[perm])
    np.testing.assert_allclose(a.P, b.P, atol=1e-12)
    assert abs(a.P.mean()) < 1e-12  # normalisation keeps the mean at zero


def test_detections_cool_the_map_and_misses_warm_it():
    tr = LikelihoodRatioTracker(n_vehicles=1)
    centre = np.array([[0.0, 0.0]])
    for _ in range(30):
        tr.update(
            centre,
            np.array([0.7]),
            np.array([[0.0, 0.0]]),
            np.array([0]),
            np.array([tr.m]),
            np.array([0.0]),
        )
    T = tr.temperature
    i, j = tr.cell_of(np.array([[0.0, 0.0], [0.6, 0.0], [3.0, 3.0]]))
    assert T[i[0], j[0]] < -15  # colder than T_0 at the detections
    assert T[i[1], j[1]] > 0  # warmer in the empty part of the footprint


def test_predict_diffuses_the_likelihood_ratio_and_conserves_it():
    tr = LikelihoodRatioTracker(n=51, n_vehicles=1)  # odd: a centre cell
    tr.P[:] = -5.0
    tr.P[25, 25] = 5.0
    mass0 = np.exp(tr.P).sum()
    tr.predict()
    assert np.exp(tr.P).sum() == pytest.approx(mass0, rel=1e-10)
    assert tr.P[25, 25] < 5.0 and tr.P[26, 25] > -5.0
    np.testing.assert_allclose(tr.P, tr.P[::-1, ::-1], atol=1e-10)  # symmetric spreading
    tr.P[:] = -800.0  # far below the floor: still finite
    tr.P[0, 0] = 0.0
    tr.predict()
    assert np.all(np.isfinite(tr.P))


def test_declaration_resets_the_disc_and_zones_detections():
    tr = LikelihoodRatioTracker(n_vehicles=1, ignore_time=5.0)
    tr.P[:] = 0.0
    tr.P[30, 20] = 20.0  # T = -20 < T_0 = -15
    declared = tr.declare(t=1.0)
    assert declared == [(pytest.approx(tr.x_centres[30]), pytest.approx(tr.y_centres[20]))]
    # a plateau (a detection disc) is declared at its centre, not at its first cell
    tr.P[:] = 0.0
    plateau = (tr._X - 1.03) ** 2 + (tr._Y + 2.11) ** 2 <= 0.45**2
    tr.P[plateau] = 18.0
    ((px, py),) = tr.declare(t=1.0)
    assert math.hypot(px - 1.03, py + 2.11) < 0.05
    tr.ignore_zones = tr.ignore_zones[:1]
    tr.P[:] = 0.0
    assert tr.temperature.min() > tr.threshold
    assert tr.declare(t=1.0) == []
    x, y = declared[0]
    det = np.array([[x + 0.2, y], [x + 2.0, y]])
    kept, owner, z = tr.filter_detections(det, np.array([0, 0]), np.array([3.0, 3.0]), t=2.0)
    np.testing.assert_array_equal(kept, det[1:])
    kept, _, _ = tr.filter_detections(det, np.array([0, 0]), np.array([3.0, 3.0]), t=7.0)
    assert len(kept) == 2  # the zone expired


def test_temperature_interpolation_is_exact_at_cell_centres_and_linear_between():
    tr = LikelihoodRatioTracker(n_vehicles=1)
    tr.P = np.add.outer(np.arange(50.0), 2 * np.arange(50.0))  # linear map
    pts = np.array([[tr.x_centres[10], tr.y_centres[7]], [0.13, -1.71]])
    T = tr.temperature_at(pts)
    assert T[0] == pytest.approx(-(10 + 14))
    fi = (0.13 + 5) / tr.dx - 0.5
    fj = (-1.71 + 5) / tr.dx - 0.5
    assert T[1] == pytest.approx(-(fi + 2 * fj))


def test_expected_information_gain():
    assert expected_information_gain(0.0, 0.95, 0.1) == pytest.approx(0.0, abs=1e-15)
    q = np.linspace(0, 0.3, 31)
    mi = expected_information_gain(q, 0.95, 0.1)
    assert np.all(np.diff(mi) > 0)  # increasing while q is small (Theorem 4.3.1's premise)
    # direct: H(report) - E[H(report | target in or out)]
    h = lambda p: -(p * math.log(p) + (1 - p) * math.log(1 - p))  # noqa: E731
    p_pos = 0.1 + 0.85 * 0.2
    assert mi[20] == pytest.approx(h(p_pos) - 0.2 * h(0.95) - 0.8 * h(0.1), rel=1e-12)


def test_theorem_4_3_1_information_is_steepest_along_the_gradient():
    """Over random smooth priors, the one-step information gain among 16 headings is largest
    within one heading of the prior's gradient in at least 90% of cases.

    The prior is a mixture of Gaussian bumps on a uniform floor, so that the mass in the square
    footprint D of side s (the proof's set-up) is exact (products of normal CDFs).
    """
    rng = np.random.default_rng(4)
    headings = np.arange(16) * 2 * np.pi / 16
    units = np.stack([np.cos(headings), np.sin(headings)], axis=1)
    step, side, area = 0.05, 0.6, 100.0
    hits, trials = 0, 300
    for _ in range(trials):
        k = 4
        centres = rng.uniform(-3, 3, (k, 2))
        widths = rng.uniform(0.8, 2.0, k)
        weights = rng.uniform(0.5, 1.5, k)
        weights *= 0.8 / weights.sum()  # 80% in the bumps, 20% uniform over the domain

        def mass(pt, centres=centres, widths=widths, weights=weights):
            lo = (pt - side / 2 - centres) / widths[:, None]
            hi = (pt + side / 2 - centres) / widths[:, None]
            boxes = np.prod(norm.cdf(hi) - norm.cdf(lo), axis=1)
            return float(weights @ boxes + 0.2 * side * side / area)

        xi = rng.uniform(-2.5, 2.5, 2)
        gains = [expected_information_gain(mass(xi + step * u), 0.95, 0.1) for u in units]
        d = xi - centres
        dens = weights / (2 * np.pi * widths**2) * np.exp(-(d**2).sum(1) / (2 * widths**2))
        grad = (dens[:, None] * -d / widths[:, None] ** 2).sum(axis=0)
        best = headings[int(np.argmax(gains))]
        diff = abs((best - math.atan2(grad[1], grad[0]) + np.pi) % (2 * np.pi) - np.pi)
        hits += diff <= 2 * np.pi / 16 + 1e-9
    assert hits / trials >= 0.9, hits / trials


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n": 2}, "at least 3"),
        ({"threshold": 1.0}, "negative"),
        ({"p_d": 0.1}, "P_f"),
        ({"bounds": (0, 1, 0, 2)}, "square"),
        ({"rho_target": 0.0}, "rho_target"),
    ],
)
def test_bad_tracker_config_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LikelihoodRatioTracker(**kwargs)


def _predict_numpy(P, diffuser):
    """The predict step as plain NumPy passes (the code the fused kernel replaced)."""
    import math as _math

    from marl_sampling.estimation.lrt import LOG_FLOOR

    top = P.max()
    ratio = np.exp(P - top)
    diffuser.step(ratio, out=ratio)
    np.maximum(ratio, _math.exp(LOG_FLOOR), out=ratio)
    return np.log(ratio) + top


def test_fused_predict_agrees_with_the_numpy_passes():
    """``predict_maps`` (``_vecmath``'s exp and log, fused with the ADI step) gives the NumPy
    passes' maps to rounding (each cell within a few ulp of its value; the exp and log are
    within 1 ulp of the C library's), on every copy of a batch, including maps reaching the
    floor and cells more than 708 below the maximum (the C library's exp takes those)."""
    from marl_sampling.estimation.diffusion import ADIDiffuser
    from marl_sampling.estimation.lrt import LOG_FLOOR, predict_maps

    rng = np.random.default_rng(4)
    d = ADIDiffuser((30, 30), 0.5, 0.03, 0.2)
    P = rng.normal(0.0, 8.0, (5, 30, 30))
    P[2, 3:9, 4:7] = -900.0  # below the floor after scaling
    P[3] += 1e4
    P[4, 10:12, 10:12] = P[4].max() - 720.0  # subnormal exponentials, kept by the C library
    expected = [_predict_numpy(p.copy(), d) for p in P]
    predict_maps(P, d)
    for b in range(5):
        np.testing.assert_allclose(P[b], expected[b], rtol=4e-16, atol=4e-14, err_msg=str(b))
    # without diffusion, cells more than 700 below the top stay at the floor, LOG_FLOOR + top
    still = ADIDiffuser((30, 30), 0.0, 0.03, 0.2)
    Q = rng.normal(0.0, 8.0, (2, 30, 30))
    Q[1, :5] -= 800.0
    top = Q[1].max()
    expected = [_predict_numpy(q.copy(), still) for q in Q]
    predict_maps(Q, still)
    np.testing.assert_allclose(Q, expected, rtol=4e-16, atol=4e-14)
    assert np.all(np.abs(Q[1, :5] - (LOG_FLOOR + top)) < 1e-12)
    bad = np.zeros((2, 30, 30))
    bad[1, 2, 2] = np.nan
    with pytest.raises(ValueError, match="copy 1"):
        predict_maps(bad, d)


def test_batched_footprint_masses_equal_the_trackers_own_bit_for_bit():
    """``footprint_masses`` (one kernel over B maps) gives each tracker's ``footprint_mass``
    exactly: discs inside, across the edge, outside the grid, of 0 radius, and wide ones (over
    128 cells: NumPy's pairwise summation splits them, and so must the kernel)."""
    rng = np.random.default_rng(3)
    B, K = 4, 9
    trackers = [LikelihoodRatioTracker(n=40, n_vehicles=3) for _ in range(B)]
    P = rng.normal(0.0, 3.0, (B, 40, 40))
    for t, p in zip(trackers, P):
        t.P[:] = p
    centres = rng.uniform(-5.5, 5.5, (B, K, 2))
    centres[:, 0] = (-5.0, 4.99)  # a corner
    centres[:, 1] = (20.0, 0.0)  # off the grid
    radii = rng.uniform(0.2, 1.0, (B, K))
    radii[:, 2] = 0.0
    radii[:, 3] = 1.6  # ~200 cells of 0.25 m
    radii[:, 4] = 3.5  # ~600 cells
    got = footprint_masses(P, trackers[0], centres, radii)
    want = np.stack([t.footprint_mass(c, r) for t, c, r in zip(trackers, centres, radii)])
    assert want[:, 4].min() > 0 and np.all(want[:, 1] == 0)
    np.testing.assert_array_equal(got, want)


ADI_FIRST = """
import numpy as np
from marl_sampling.estimation.diffusion import ADIDiffuser
from tests import recorded
ADIDiffuser((50, 50), 0.5, 0.03, 0.2).step(np.random.default_rng(1).random((50, 50)))
trace = recorded.play_case("target_detection_v0", "info-gain")
print(recorded.trace_digest(trace) == recorded.load("target_detection_v0")["info-gain"]["digest"])
"""


@pytest.mark.slow
def test_the_predict_steps_adi_does_not_depend_on_the_order_of_compilation(tmp_path):
    """In a fresh numba cache, compiling ``ADIDiffuser.step`` before the env's predict step
    leaves the recorded ``info-gain`` episode (the one whose reward sees the maps' last bits)
    the same: the predict step's ADI is inlined, so it always takes the predict step's flags
    (as a separate kernel it took them only when compiled in the same process)."""
    import pathlib
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", ADI_FIRST],
        cwd=pathlib.Path(__file__).resolve().parents[2],
        env={"NUMBA_CACHE_DIR": str(tmp_path), "MARL_SAMPLING_QUIET": "1", "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"
