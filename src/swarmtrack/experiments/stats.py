"""Statistics over seeds: the mean with a percentile-bootstrap 95% interval, and the interquartile mean.

With 5 seeds a t-interval leans on normality the success rates do not have (they pile up at 0 and 1);
the percentile bootstrap (Efron & Tibshirani 1993, ch. 13) does not, at the price of being too
narrow for very few seeds. The interquartile mean (Agarwal et al., NeurIPS 2021) is the mean of the
middle half, robust to one outlying seed (computed as rliable does). Fewer than two seeds give no interval (NaN).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import trim_mean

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
    """The interquartile mean as rliable computes it (``scipy.stats.trim_mean(x, 0.25)``): the mean after
    dropping floor(n/4) values at each end, so 4 or 5 seeds give the mean of the middle 2 or 3."""
    x = np.asarray(values, dtype=float).ravel()
    return float(trim_mean(x, 0.25)) if x.size else float("nan")
