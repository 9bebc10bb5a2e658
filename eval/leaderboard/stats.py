"""Interval statistics of per-episode values: rliable's estimates for one task, reproducibly.

What the leaderboard ranks by and what ``train/`` reports for a policy: the interquartile mean
(IQM, the 25 % trimmed mean), the mean and the 95 % stratified-bootstrap interval of the IQM
(Agarwal et al. 2021, "Deep Reinforcement Learning at the Edge of the Statistical Precipice").
It imports nothing else of ``eval``, so that ``train/`` can use it without the leaderboard.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.stats import trim_mean

BOOTSTRAP_REPS = 2000


BOOTSTRAP_SEED = 0


def interval_estimates(values) -> dict:
    """IQM, mean and 95% stratified-bootstrap (percentile) intervals of per-episode values.

    The estimates of rliable's ``get_interval_estimates`` for one task (the IQM is rliable's
    ``aggregate_iqm``, the 25 % trimmed mean; one task makes the stratified bootstrap a plain
    bootstrap over episodes; the interval is arch's percentile interval), computed with every
    resample drawn at once, for two reasons (``tests/eval/test_eval.py`` checks the result equals
    rliable's own bootstrap with the same draws):

    * reproducibility: rliable 1.2's ``StratifiedBootstrap.update_indices`` resamples with
      ``np.random.choice``, NumPy's global generator, whatever ``random_state`` it is given, so
      the same results gave other intervals from run to run; here the draws come from
      ``numpy.random.default_rng(BOOTSTRAP_SEED)``;
    * speed: its Python loop over the resamples took about 1 s per row (2,000 calls of scipy's
      ``trim_mean``), most of a leaderboard's time; vectorised it takes about 3 ms.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rliable's dependencies warn at import
        from rliable import metrics as rm  # optional: the eval extra

    x = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        raise ValueError("interval_estimates needs at least one value")
    scale = float(np.max(np.abs(x)))
    if scale > 1e300:  # sums of finite values could overflow: estimate on x / scale (equivariant)
        return {k: v * scale for k, v in interval_estimates(x / scale).items()}
    g = np.random.default_rng(BOOTSTRAP_SEED)
    samples = x[g.integers(0, x.size, size=(BOOTSTRAP_REPS, x.size))]  # resampled episodes
    boot = np.column_stack([trim_mean(samples, 0.25, axis=1), samples.mean(axis=1)])
    (lo_iqm, _), (hi_iqm, _) = np.percentile(boot, [2.5, 97.5], axis=0)
    return {
        "iqm": float(rm.aggregate_iqm(x)),
        "mean": float(x.mean()),
        "ci_low": float(lo_iqm),
        "ci_high": float(hi_iqm),
    }
