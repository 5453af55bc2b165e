"""Means with 95% intervals over independent samples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Two-sided 97.5% quantiles of Student's t for 1..30 degrees of freedom.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
         2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
         2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


@dataclass(frozen=True)
class Interval:
    """A mean over n independent samples and its 95% interval (None when n < 2)."""

    mean: float
    low: float | None
    high: float | None
    n: int

    def as_dict(self) -> dict:
        ci = None if self.low is None else [self.low, self.high]
        return {"mean": self.mean, "ci95": ci, "n": self.n}

    def __str__(self) -> str:
        if self.low is None:
            return f"{self.mean:.2f} (one sample, no interval)"
        return f"{self.mean:.2f} [{self.low:.2f}, {self.high:.2f}]"


def t_quantile(df: int) -> float:
    if df < 1:
        raise ValueError("an interval needs at least two samples")
    return _T975[df - 1] if df <= len(_T975) else 1.96 + 2.4 / df


def mean_interval(values, floor: float | None = 0.0) -> Interval:
    """Mean and Student-t 95% interval of independent samples, clipped below at `floor`
    (counts and rates cannot be negative; None: no clipping)."""
    x = np.asarray(values, dtype=np.float64).ravel()
    if len(x) == 0:
        raise ValueError("no samples to average")
    mean = float(x.mean())
    if len(x) < 2:
        return Interval(mean, None, None, 1)
    half = t_quantile(len(x) - 1) * float(x.std(ddof=1)) / np.sqrt(len(x))
    low = mean - half if floor is None else max(floor, mean - half)
    return Interval(mean, low, mean + half, len(x))


def grouped_interval(values, groups, floor: float | None = 0.0) -> Interval:
    """The interval over group means: samples that share a group (series played by the same
    learned policies) are not independent, the groups are."""
    values, groups = np.asarray(values, dtype=np.float64).ravel(), np.asarray(groups).ravel()
    keys, index = np.unique(groups, return_inverse=True)
    means = np.bincount(index, weights=values) / np.bincount(index)
    return mean_interval(means, floor)
