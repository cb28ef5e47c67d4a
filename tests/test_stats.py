import numpy as np
import pytest
from scipy import stats as st

from endocrine.lab import stats


def test_rank_sum_is_scipys():
    rng = np.random.default_rng(1)
    a, b = rng.normal(0, 1, 30), rng.normal(0.5, 1, 25)
    U, p = stats.rank_sum(a, b)
    ref = st.mannwhitneyu(a, b, alternative="two-sided")
    assert (U, p) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue))


def test_a_test_by_hand():
    # a = [1, 3], b = [2, 2]: pairs (1,2) (1,2) lose, (3,2) (3,2) win -> A = 2/4 = 0.5
    assert stats.a_test([1, 3], [2, 2]) == 0.5
    # a = [3, 4], b = [1, 4]: (3>1) 1, (3<4) 0, (4>1) 1, (4=4) 0.5 -> 2.5/4
    assert stats.a_test([3, 4], [1, 4]) == 0.625
    assert stats.a_test([1, 2], [3, 4]) == 0.0
    assert stats.a_test([5], [1, 2, 3]) == 1.0
    with pytest.raises(ValueError):
        stats.a_test([], [1])


def test_a_test_equals_pairwise_definition():
    rng = np.random.default_rng(2)
    a, b = rng.integers(0, 5, 17), rng.integers(0, 5, 11)
    pairs = np.mean([(x > y) + 0.5 * (x == y) for x in a for y in b])
    assert stats.a_test(a, b) == pytest.approx(pairs)


def test_magnitudes_are_symmetric():
    assert [stats.magnitude(a) for a in (0.5, 0.56, 0.64, 0.71, 0.44, 0.36, 0.29)] == \
        ["negligible", "small", "medium", "large", "small", "medium", "large"]


def test_compare_names_the_better_side():
    c = stats.compare([10, 11, 12, 13, 14], [1, 2, 3, 4, 5], "hormone", "timer", "energy_efficiency")
    assert c.better == "hormone" and c.A == 1.0 and c.magnitude == "large" and c.p < 0.05
    c = stats.compare([1, 2, 3], [1, 2, 3], "x", "y", "m")
    assert c.better == "neither"
    c = stats.compare([10, 11, 12, 13, 14], [1, 2, 3, 4, 5], "a", "b", "energy", higher_is_better=False)
    assert c.better == "b"


def test_cumulative_mean_consistency():
    rng = np.random.default_rng(3)
    x = rng.normal(100, 5, 60)
    rows, enough = stats.cumulative_mean_consistency(x)
    assert rows[0][0] == 2 and len(rows) == 59
    n, mean, lo, hi, dev = rows[-1]
    assert lo < mean < hi and dev < 0.05
    # by hand for n = 60: t * s / sqrt(n) / mean
    half = st.t.ppf(0.975, 59) * x.std(ddof=1) / np.sqrt(60)
    assert dev == pytest.approx(half / x.mean())
    assert enough is not None and all(r[4] < 0.05 for r in rows if r[0] >= enough)
    noisy = rng.normal(1, 10, 20)
    assert stats.cumulative_mean_consistency(noisy)[1] is None


def test_a_test_consistency_and_robustness():
    x = np.random.default_rng(4).normal(0, 1, 300)
    rows = stats.a_test_consistency(x, sizes=(5, 100), subsamples=20)
    assert rows[0]["max_A_deviation"] > rows[1]["max_A_deviation"]
    assert rows[1]["consistent"]
    rob = stats.robustness({0: [1, 2, 3], 10: [1, 2, 3], 20: [7, 8, 9]}, baseline=10)
    assert [r["A"] for r in rob] == [0.5, 0.5, 1.0]
