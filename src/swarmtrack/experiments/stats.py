"""Statistics over seeds: the mean with a percentile-bootstrap 95% interval, and the interquartile mean.

With 5 seeds a t-interval leans on normality the success rates do not have (they pile up at 0 and 1);
the percentile bootstrap (Efron & Tibshirani 1993, ch. 13) does not, at the price of being too
narrow for very few seeds. The interquartile mean (Agarwal et al., NeurIPS 2021) is the mean of the
middle half, robust to one outlying seed. Fewer than two seeds give no interval (NaN).
"""

from __future__ import annotations

import numpy as np

BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0  # the resampling is seeded too: the same runs give the same interval


def bootstrap_ci(values, confidence: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
                 seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """Percentile-bootstrap interval of the mean of ``values`` along axis 0 (NaN when fewer than 2).

    ``values`` may have trailing axes (e.g. seeds x evaluation points): each column gets its interval.
    """
    x = np.asarray(values, dtype=float)
    if x.shape[0] < 2:
        nan = np.full(x.shape[1:], np.nan)
        return (float(nan), float(nan)) if nan.ndim == 0 else (nan, nan)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.shape[0], size=(resamples, x.shape[0]))
    means = x[idx].mean(axis=1)  # [resamples, ...]
    tail = (1 - confidence) / 2 * 100
    low, high = np.percentile(means, [tail, 100 - tail], axis=0)
    return (float(low), float(high)) if np.ndim(low) == 0 else (low, high)


def iqm(values) -> float:
    """The interquartile mean: the mean of the values left after dropping the lowest and the highest
    quarter, with the boundary values weighted by the fraction of them inside (so it is defined and
    continuous for any count): 4 values give the mean of the middle two, 5 values (3 x2 + 4 x3 + 3 x4) / 10
    for x1 <= ... <= x5."""
    x = np.sort(np.asarray(values, dtype=float).ravel())
    n = x.size
    if n == 0:
        return float("nan")
    # Each value covers [i/n, (i+1)/n) of the sample's quantile range; keep the part in [1/4, 3/4).
    lo, hi = np.arange(n) / n, np.arange(1, n + 1) / n
    weight = np.clip(np.minimum(hi, 0.75) - np.maximum(lo, 0.25), 0, None)
    return float((weight * x).sum() / weight.sum())
