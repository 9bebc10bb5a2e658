"""Bayesian estimation of decorrelation scales (section 5.6) and the explore/exploit metric (5.37).

The parameters theta (a constant scale pair (sigma, tau), or the dip parameters of (5.15): base
scale, location, strength, width) take values on a grid of candidates; each node is a hypothesis
with prior mass (uniform unless given). The measurements z (D,) at r~ (D, 3) are a zero-mean
Gaussian vector with covariance M(theta) = C(r~, r~; theta) + sigma~_0 I (section 2.2), so

    log P(z | theta) = -1/2 z^T M^-1 z - 1/2 log|M|   (+ const),                    (5.34)

the form docs/ARCHITECTURE.md gives for (5.34) (the printed exponent has the wrong sign and no
determinant).
It is computed from the Cholesky factor M = L L^T: with w = L^-1 z, log P = -1/2 w.w -
sum log L_dd, dropping -(D/2) log 2 pi, which is the same for every candidate. The posterior

    P(theta | z) = a P(z | theta) P(theta)                                          (5.35)

(the printed P(z) is the prior P(theta); a normalises) is normalised in the log domain by
log-sum-exp. Marginals (5.36) sum the posterior masses over the other axes (the text integrates
the likelihood over tau; with a uniform prior that is the same up to normalisation).

``ScaleFilter`` is the recursive form of 5.6: each ``update(points, values)`` adds
log P(z_new | z_old, theta) to every candidate's log-likelihood, using a block extension of that
candidate's Cholesky factor (O(k D^2) per candidate for k new values), which equals the batch
(5.34) on all values received. ``scale_posterior`` is one update from nothing.

The metric (5.37): K = KL(P_sigma || P_delta) / KL(P_sigma || P_1), on the candidate nodes of one
axis: P_1 puts 1/m on each of the m nodes and P_delta, the narrow Gaussian standing in for the
Dirac at the mode sigma^, puts masses proportional to exp(-(sigma_i - sigma^)^2 / (2 w^2)) on the
nodes (normalised, in the log domain so that no node has zero mass). The width w defaults to a
quarter of the smallest node spacing of that axis (assumed): a posterior concentrated on one
node gives K ~ 0 (the mode's neighbours get e^-8 of its mass), and a broad one K of order one or
more. A perfectly flat posterior has KL(P_sigma || P_1) = 0 and K = inf.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dpotrf
from scipy.special import logsumexp

from marl_sampling._validation import as_array, positive
from marl_sampling.estimation.gp import solve_lower
from marl_sampling.fields.covariance import evaluate_scales, jittered_covariance, pairwise_se
from marl_sampling.fields.scales import ConstantScales, Dip, DipScales

DIRAC_WIDTH_FRACTION = 0.25  # w of P_delta in (5.37), as a fraction of the node spacing
# Largest block the Cholesky extension takes at once; bigger updates are split (the sequential
# decomposition is exact). Small blocks keep LAPACK in its unblocked, single-threaded path,
# which on a busy two-core machine was much faster than OpenBLAS's threaded one.
BLOCK = 32
# A candidate whose log posterior falls this many nats below the best one's is dropped for good
# (assumed): its mass is then below e^-40 ~ 4e-18 of the best's, and its Cholesky factor, the
# O(D^2) memory of every candidate, is freed.
PRUNE_NATS = 40.0


def _axis(values, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a number or a non-empty 1-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has a non-finite candidate: {arr}")
    if arr.size > 1 and np.any(np.diff(arr) <= 0):
        raise ValueError(f"{name} candidates must be strictly increasing, got {arr}")
    return arr


def _normalise(log_w: np.ndarray) -> np.ndarray:
    finite = np.isfinite(log_w)
    if not finite.any():
        raise ValueError("every candidate has zero posterior probability")
    return log_w - logsumexp(log_w[finite])


def kl_metric(axis_values, probabilities, dirac_width: float | None = None) -> float:
    """The explore/exploit metric K of (5.37) for a marginal ``probabilities`` (m,) on the
    candidate nodes ``axis_values`` (m,); see the module docstring for P_1, P_delta and w.
    """
    x = _axis(axis_values, "axis_values")
    p = as_array(probabilities, "probabilities", (len(x),))
    if np.any(p < 0) or not math.isclose(float(p.sum()), 1.0, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError(f"probabilities must be non-negative and sum to 1, got sum {p.sum()}")
    if len(x) == 1:
        return 0.0
    if dirac_width is None:
        w = DIRAC_WIDTH_FRACTION * float(np.min(np.diff(x)))
    else:
        w = positive(dirac_width, "dirac_width")
    mode = x[int(np.argmax(p))]
    log_q = -((x - mode) ** 2) / (2.0 * w * w)
    log_q -= logsumexp(log_q)
    nz = p > 0
    log_p = np.log(p[nz])
    num = float(np.sum(p[nz] * (log_p - log_q[nz])))  # KL(P_sigma || P_delta)
    den = float(np.sum(p[nz] * (log_p + math.log(len(x)))))  # KL(P_sigma || P_1)
    num, den = max(num, 0.0), max(den, 0.0)
    if den == 0.0:
        return math.inf if num > 0.0 else 0.0
    return num / den


@dataclass(frozen=True)
class ScalePosterior:
    """A posterior over a grid of scale parameters.

    names : the axis names, in order. axes : the candidate values of each axis (1-D arrays).
    log_likelihood, log_posterior : arrays of shape ``tuple(len(a) for a in axes)``; the
        likelihood is (5.34) up to a constant, the posterior normalised (5.35). Candidates that
        do not give a valid scale function (e.g. a dip deeper than the base) hold -inf.
    """

    names: tuple
    axes: tuple
    log_likelihood: np.ndarray
    log_posterior: np.ndarray

    @property
    def probabilities(self) -> np.ndarray:
        return np.exp(self.log_posterior)

    def _index(self, name: str) -> int:
        if name not in self.names:
            raise ValueError(f"unknown axis name {name!r}; axes are {self.names}")
        return self.names.index(name)

    def marginal(self, name: str) -> np.ndarray:
        """P_sigma of (5.36) for axis ``name``: the posterior summed over the other axes."""
        i = self._index(name)
        others = tuple(j for j in range(len(self.names)) if j != i)
        return np.exp(logsumexp(self.log_posterior, axis=others)) if others else self.probabilities

    def mode(self) -> dict:
        """The candidate with the largest posterior mass (the MAP estimate), by axis name."""
        idx = np.unravel_index(int(np.argmax(self.log_posterior)), self.log_posterior.shape)
        return {n: float(a[i]) for n, a, i in zip(self.names, self.axes, idx)}

    def marginal_mode(self, name: str) -> float:
        """The node of axis ``name`` with the largest marginal mass."""
        return float(self.axes[self._index(name)][int(np.argmax(self.marginal(name)))])

    def kl_metric(self, name: str, dirac_width: float | None = None) -> float:
        """K of (5.37) for the marginal of axis ``name``."""
        return kl_metric(self.axes[self._index(name)], self.marginal(name), dirac_width)


class ScaleFilter:
    """Recursive Bayesian estimate of scale parameters on a candidate grid (section 5.6).

    make_scales : ``make_scales(**params) -> scale function``, called once per candidate with
        one value of every axis; a ``ValueError`` (invalid parameters) excludes the candidate.
    axes : ``{name: candidates}``, each a number or a strictly increasing 1-D array.
    noise_variance : sigma~_0 as a variance, > 0.
    log_prior : optional array of the grid's shape (log prior masses, up to a constant);
        default uniform over the nodes.

    prune_nats : after each ``update``, candidates whose log posterior is more than this below
        the best are dropped for good (log-likelihood -inf, factor freed). Default
        ``PRUNE_NATS`` (40: a dropped candidate had under 4e-18 of the best one's mass, so
        the posterior changes by less than that unless the data would later have revived it);
        None keeps every candidate (the exact recursion).

    Every measurement received is kept (no window): memory O(D^2) and cost O(k D^2) per
    candidate still tracked and update. Without pruning, the 33 candidates of
    ``explore_exploit`` over 36 h of eight vehicles' measurements (D = 1,152) hold 354 MB of
    factors; pruning keeps only the candidates the data have not ruled out (the measured effect:
    ``docs/speed-log.md``).
    """

    def __init__(
        self,
        make_scales: Callable,
        axes: dict,
        noise_variance,
        log_prior=None,
        prune_nats: float | None = PRUNE_NATS,
    ):
        if not axes:
            raise ValueError("axes must name at least one parameter")
        self.names = tuple(axes)
        self.axes = tuple(_axis(v, f"axes[{n!r}]") for n, v in axes.items())
        self.shape = tuple(len(a) for a in self.axes)
        self._noise = positive(noise_variance, "noise_variance")
        self._prune = None if prune_nats is None else positive(prune_nats, "prune_nats")
        if log_prior is None:
            self._log_prior = np.zeros(self.shape)
        else:
            lp = np.asarray(log_prior, dtype=np.float64)
            if lp.shape != self.shape or np.any(np.isnan(lp)) or np.any(lp == np.inf):
                raise ValueError(f"log_prior must be a {self.shape} array without NaN or +inf")
            self._log_prior = lp
        self._scales = []
        for values in itertools.product(*self.axes):
            try:
                s = make_scales(**dict(zip(self.names, values)))
                evaluate_scales(s, np.empty((0, 3)))
            except ValueError:
                s = None
            self._scales.append(s)
        if all(s is None for s in self._scales):
            raise ValueError("no candidate of the grid gives a valid scale function")
        size = len(self._scales)
        self._pts = np.empty((0, 3))
        self._L = [np.empty((0, 0), order="F") for _ in range(size)]
        self._w = [np.empty(0) for _ in range(size)]
        self._sc = [np.empty((0, 3)) for _ in range(size)]
        self._loglik = np.array([0.0 if s is not None else -math.inf for s in self._scales])

    def __len__(self) -> int:
        return len(self._pts)

    @property
    def tracked(self) -> int:
        """How many candidates are still tracked (valid and not pruned)."""
        return sum(s is not None for s in self._scales)

    def update(self, points, values) -> ScalePosterior:
        """Assimilate measurements ``values`` (k,) at ``points`` (k, 3); return the posterior."""
        p = as_array(points, "points", (-1, 3))
        z = as_array(values, "values", (len(p),))
        for a in range(0, len(p), BLOCK):
            pb, zb = p[a : a + BLOCK], z[a : a + BLOCK]
            for c, scales in enumerate(self._scales):
                if scales is not None:
                    self._extend(c, scales, pb, zb)
            self._pts = np.concatenate([self._pts, pb])
        if self._prune is not None:
            self._prune_candidates()
        return self.posterior()

    def _prune_candidates(self) -> None:
        log_post = self._loglik + self._log_prior.ravel()
        best = float(np.max(log_post))
        for c in np.flatnonzero(log_post < best - self._prune):
            if self._scales[c] is not None:
                self._scales[c], self._loglik[c] = None, -math.inf
                self._L[c] = np.empty((0, 0), order="F")
                self._w[c] = np.empty(0)
                self._sc[c] = np.empty((0, 3))

    def _extend(self, c: int, scales, p: np.ndarray, z: np.ndarray) -> None:
        """Block Cholesky extension of candidate c's M; adds log P(z_new | z_old) to it."""
        try:
            sc = evaluate_scales(scales, p)
        except ValueError:  # invalid where these points are: the candidate is ruled out
            self._scales[c], self._loglik[c] = None, -math.inf
            return
        L, w, old = self._L[c], self._w[c], self._sc[c]
        n, k = len(L), len(p)
        m_nn = jittered_covariance(p, sc, self._noise)  # M of (2.6), below (2.7)
        r = z.copy()
        if n:
            l21t = solve_lower(L, pairwise_se(self._pts, p, old, sc))  # L_11^-1 M_12, (n, k)
            m_nn -= l21t.T @ l21t
            r -= l21t.T @ w
        l22, info = dpotrf(m_nn, lower=1, clean=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"M is not positive definite for candidate {c}")
        w22 = solve_lower(l22, r)
        # (5.34) corrected: the conditional log-density of the new block given the old one.
        self._loglik[c] += -0.5 * float(w22 @ w22) - float(np.sum(np.log(np.diag(l22))))
        Lnew = np.zeros((n + k, n + k), order="F")
        Lnew[:n, :n] = L
        if n:
            Lnew[n:, :n] = l21t.T
        Lnew[n:, n:] = l22
        self._L[c] = Lnew
        self._w[c] = np.concatenate([w, w22])
        self._sc[c] = np.concatenate([old, sc])

    def posterior(self) -> ScalePosterior:
        loglik = self._loglik.reshape(self.shape).copy()
        return ScalePosterior(
            names=self.names,
            axes=self.axes,
            log_likelihood=loglik,
            log_posterior=_normalise(loglik + self._log_prior),
        )


def scale_posterior(
    points, values, noise_variance, make_scales: Callable, axes: dict, log_prior=None
) -> ScalePosterior:
    """The posterior (5.35) over the grid ``axes`` from all ``values`` at ``points`` at once."""
    return ScaleFilter(make_scales, axes, noise_variance, log_prior).update(points, values)


def constant_scales(sigma: float, tau: float) -> ConstantScales:
    """sigma_x = sigma_y = sigma (km), tau (h): the stationary field of 5.2 and 5.7."""
    return ConstantScales(sigma, sigma, tau)


def dip_scales(
    base_sigma: float, x0: float, y0: float, strength: float, width: float, tau: float
) -> DipScales:
    """One dip of (5.15) (base scale, location, strength, width; km) and a constant tau (h):
    the parameters 5.7 names for the nonstationary case."""
    return DipScales(base_sigma, (Dip(x0, y0, strength, width),), base_tau=tau, temporal_dip=None)


def constant_scale_filter(
    sigma, tau, noise_variance, log_prior=None, prune_nats: float | None = PRUNE_NATS
) -> ScaleFilter:
    """A ``ScaleFilter`` over constant scales: axes ``sigma`` (km) and ``tau`` (h)."""
    axes = {"sigma": sigma, "tau": tau}
    return ScaleFilter(constant_scales, axes, noise_variance, log_prior, prune_nats)


def dip_scale_filter(
    base_sigma, x0, y0, strength, width, tau, noise_variance, log_prior=None
) -> ScaleFilter:
    """A ``ScaleFilter`` over one dip of (5.15): axes base_sigma, x0, y0, strength, width (km),
    tau (h). Candidates whose dip is not shallower than the base are excluded."""
    axes = {
        "base_sigma": base_sigma,
        "x0": x0,
        "y0": y0,
        "strength": strength,
        "width": width,
        "tau": tau,
    }
    return ScaleFilter(dip_scales, axes, noise_variance, log_prior)
