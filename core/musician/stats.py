"""Statistics over seeds, on scipy.stats: t-based confidence intervals and Wilcoxon tests.

Sweeps (:mod:`musician.sweep`) summarise each metric over the seeds of a group with
:func:`summarise` (mean, sample std, the 95 % t confidence interval of the mean, min, max) and
compare two learners run on the same seeds with :func:`paired_difference` (the mean paired
difference, its t interval and the two-sided Wilcoxon signed-rank p-value). Claims
(:mod:`musician.claims`) test a direction with :func:`wilcoxon_p` and ``alternative`` one-sided:
with n seeds the smallest exact two-sided p is ``2 / 2**n`` (0.0625 for n = 5, so a two-sided
test at 0.05 can never decide with five seeds), the smallest one-sided p ``1 / 2**n``
(0.03125 for n = 5).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

CONFIDENCE = 0.95
"""Level of every confidence interval."""
ALPHA = 0.05
"""Significance level of every test."""


@dataclass(frozen=True)
class Summary:
    """A metric over ``n`` seeds; the interval is ``None`` for fewer than two values."""

    n: int
    mean: float | None
    std: float | None
    ci_low: float | None
    ci_high: float | None
    min: float | None
    max: float | None


@dataclass(frozen=True)
class PairedDifference:
    """``a - b`` over ``n`` paired seeds: mean, its confidence interval, the two-sided Wilcoxon
    signed-rank p-value (``None`` when undefined: no pairs, or every difference zero)."""

    n: int
    mean_diff: float | None
    ci_low: float | None
    ci_high: float | None
    p_value: float | None


def mean_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> tuple[float | None, float | None]:
    """The t confidence interval of the mean of ``values`` (``(None, None)`` below two values;
    a zero-width interval when all values are equal)."""
    x = np.asarray(values, float)
    if len(x) < 2:
        return None, None
    mean = float(np.mean(x))
    sem = float(stats().sem(x))
    if sem == 0.0:
        return mean, mean
    low, high = stats().t.interval(confidence, len(x) - 1, loc=mean, scale=sem)
    return float(low), float(high)


def summarise(values: Sequence[float]) -> Summary:
    """n, mean, sample standard deviation, 95 % interval of the mean, min and max."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    if len(x) == 0:
        return Summary(0, None, None, None, None, None, None)
    low, high = mean_interval(x)
    std = float(np.std(x, ddof=1)) if len(x) > 1 else None
    return Summary(len(x), float(np.mean(x)), std, low, high, float(np.min(x)), float(np.max(x)))


def wilcoxon_p(differences: Sequence[float], alternative: str = "two-sided") -> float | None:
    """The Wilcoxon signed-rank p-value of ``differences`` (exact for small samples without
    ties); ``alternative`` is ``"two-sided"``, ``"greater"`` (the differences tend to be > 0)
    or ``"less"``. ``None`` when undefined (no differences, or all of them zero)."""
    d = np.asarray(differences, float)
    if len(d) == 0 or not np.any(d != 0):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = float(stats().wilcoxon(d, alternative=alternative).pvalue)
    return p if math.isfinite(p) else None


def paired_difference(a: Sequence[float], b: Sequence[float]) -> PairedDifference:
    """``a - b`` pairwise (same seeds, same order): mean, t interval, two-sided Wilcoxon p."""
    d = np.asarray(a, float) - np.asarray(b, float)
    if len(d) == 0:
        return PairedDifference(0, None, None, None, None)
    low, high = mean_interval(d)
    return PairedDifference(len(d), float(np.mean(d)), low, high, wilcoxon_p(d))


def stats():
    """scipy.stats, imported on first use (keeps ``import musician`` light)."""
    import scipy.stats

    return scipy.stats
