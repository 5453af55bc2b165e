"""Means with 95% intervals over independent samples."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np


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


@functools.lru_cache(maxsize=None)
def t_quantile(df: int) -> float:
    """The 0.975 quantile of Student's t with `df` degrees of freedom (a two-sided 95% interval),
    to rounding: P(|T| < t) = 0.95 solved by bisection over its closed form for integer df
    (Abramowitz and Stegun 26.7.3 and 26.7.4); past 1000 df, the expansion in 1/df of 26.7.5."""
    if df < 1:
        raise ValueError("an interval needs at least two samples")
    if df > 1000:
        x = 1.959963984540054  # the normal distribution's 0.975 quantile
        g = ((x**3 + x) / 4, (5 * x**5 + 16 * x**3 + 3 * x) / 96, (3 * x**7 + 19 * x**5 + 17 * x**3 - 15 * x) / 384,
             (79 * x**9 + 776 * x**7 + 1482 * x**5 - 1920 * x**3 - 945 * x) / 92160)
        return x + sum(gk / df ** (k + 1) for k, gk in enumerate(g))
    low, high = 0.0, 13.0  # t(1) = 12.706...
    for _ in range(200):
        mid = (low + high) / 2
        if mid in (low, high):
            break
        low, high = (mid, high) if _t_central(mid, df) < 0.95 else (low, mid)
    return (low + high) / 2


def _t_central(t: float, df: int) -> float:
    """P(|T| < t) for Student's t with integer df (Abramowitz and Stegun 26.7.3, 26.7.4)."""
    theta = math.atan(t / math.sqrt(df))
    s, c2 = math.sin(theta), math.cos(theta) ** 2
    if df % 2 == 0:  # sin(theta) (1 + c2/2 + 1*3/(2*4) c2^2 + ... to c2^((df-2)/2))
        term = total = 1.0
        for k in range(1, df // 2):
            term *= (2 * k - 1) / (2 * k) * c2
            total += term
        return s * total
    if df == 1:
        return 2 * theta / math.pi
    term = total = math.cos(theta)  # (2/pi) (theta + sin(theta) (c + 2/3 c^3 + ... to c^(df-2)))
    for k in range(1, (df - 1) // 2):
        term *= (2 * k) / (2 * k + 1) * c2
        total += term
    return 2 / math.pi * (theta + s * total)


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
