"""Statistics used throughout the thesis (spec section 5), on scipy where scipy has them.

* Mann-Whitney U / Wilcoxon rank-sum, two-sided (:func:`rank_sum`, scipy).
* The Vargha-Delaney A-test, with the small / medium / large thresholds 0.56 / 0.64 / 0.71,
  symmetric about 0.5 (:func:`a_test`, :func:`magnitude`), as in the Spartan package.
* The cumulative-mean consistency test (Robinson 2004): how many replicates are enough
  (:func:`cumulative_mean_consistency`).
* The A-test consistency analysis (:func:`a_test_consistency`).
* One-parameter robustness sweeps scored by the A-test against a baseline value
  (:func:`robustness`).

>>> a_test([1, 2, 3], [1, 2, 3])
0.5
>>> a_test([4, 5, 6], [1, 2, 3]), magnitude(1.0)
(1.0, 'large')
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

THRESHOLDS = {"small": 0.56, "medium": 0.64, "large": 0.71}


def rank_sum(a, b) -> tuple[float, float]:
    """(U statistic of a, two-sided p-value): scipy's Mann-Whitney U test."""
    res = _st.mannwhitneyu(np.asarray(a, float), np.asarray(b, float), alternative="two-sided")
    return float(res.statistic), float(res.pvalue)


def a_test(a, b) -> float:
    """Vargha-Delaney A: the probability that a value from ``a`` exceeds one from ``b`` (ties
    count a half). 0.5: no difference; 1: every a larger."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    m, n = len(a), len(b)
    if m == 0 or n == 0:
        raise ValueError("the A-test needs two non-empty samples")
    ranks = _st.rankdata(np.concatenate([a, b]))
    r1 = ranks[:m].sum()
    return float((r1 / m - (m + 1) / 2) / n)


def magnitude(A: float) -> str:
    """negligible, small, medium or large, symmetric about 0.5."""
    d = max(A, 1 - A)
    if d >= THRESHOLDS["large"]:
        return "large"
    if d >= THRESHOLDS["medium"]:
        return "medium"
    if d >= THRESHOLDS["small"]:
        return "small"
    return "negligible"


@dataclass
class Comparison:
    a: str
    b: str
    metric: str
    median_a: float
    median_b: float
    p: float
    A: float
    magnitude: str
    n_a: int
    n_b: int
    better: str            # a, b, or "neither" (p >= alpha)

    def to_json(self) -> dict:
        return dict(self.__dict__)


def compare(a, b, name_a: str, name_b: str, metric: str, higher_is_better: bool = True,
            alpha: float = 0.05) -> Comparison:
    a, b = np.asarray(a, float), np.asarray(b, float)
    _, p = rank_sum(a, b)
    A = a_test(a, b)
    if p >= alpha or math.isnan(p):
        better = "neither"
    elif (A > 0.5) == higher_is_better:
        better = name_a
    else:
        better = name_b
    return Comparison(name_a, name_b, metric, float(np.median(a)), float(np.median(b)), p, A, magnitude(A),
                      len(a), len(b), better)


def cumulative_mean_consistency(values, alpha: float = 0.05, threshold: float = 0.05):
    """Robinson's cumulative mean with its confidence interval as replicates grow.

    Returns (rows, enough): rows of (n, mean, low, high, relative deviation) for n = 2..N, and
    the smallest n from which the relative deviation (CI half-width / |mean|) stays below
    ``threshold`` (None if it never does)."""
    x = np.asarray(values, float)
    rows, enough = [], None
    for n in range(2, len(x) + 1):
        s = x[:n]
        mean = float(s.mean())
        half = float(_st.t.ppf(1 - alpha / 2, n - 1) * s.std(ddof=1) / math.sqrt(n))
        dev = half / abs(mean) if mean != 0 else (0.0 if half == 0 else math.inf)
        rows.append((n, mean, mean - half, mean + half, dev))
    for k in range(len(rows)):
        if all(r[4] < threshold for r in rows[k:]):
            enough = rows[k][0]
            break
    return rows, enough


def a_test_consistency(values, sizes=(5, 50, 75, 100), subsamples: int = 20, seed: int = 0):
    """For each sample size: ``subsamples`` random subsamples (with replacement) of the
    replicates, each compared by the A-test with the first; the largest distance of A from
    0.5 per size. A size is consistent when that stays below the small threshold."""
    x = np.asarray(values, float)
    rng = np.random.default_rng(seed)
    out = []
    for s in sizes:
        draws = [rng.choice(x, size=s, replace=True) for _ in range(subsamples)]
        worst = max(abs(a_test(d, draws[0]) - 0.5) for d in draws[1:]) if subsamples > 1 else 0.0
        out.append({"size": s, "max_A_deviation": worst, "max_A": 0.5 + worst,
                    "consistent": 0.5 + worst < THRESHOLDS["small"]})
    return out


def robustness(by_value: dict, baseline) -> list[dict]:
    """A-test of each parameter value's replicates against the baseline value's."""
    base = by_value[baseline]
    return [{"value": v, "A": a_test(xs, base), "magnitude": magnitude(a_test(xs, base)),
             "median": float(np.median(xs)), "n": len(xs)} for v, xs in by_value.items()]
