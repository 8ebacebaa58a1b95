"""The one statistics module: each statistic on hand-worked numbers, the scipy-based bootstrap against the
textbook resampling written out in numpy, and the tables, the benchmarks and the book using the same objects."""

from __future__ import annotations

import numpy as np
import pytest

from ddpgfd_core.analysis import results, statistics
from ddpgfd_core.analysis.statistics import (bootstrap_band, bootstrap_ci, compare_methods, iqm, iqm_trimmed,
                                             mcnemar_exact_p, paired_bootstrap_diff, paired_table, success_ci,
                                             unpaired_bootstrap_diff)


def textbook_percentile_ci(x: np.ndarray, n_boot: int, seed: int, confidence: float = 0.95) -> np.ndarray:
    """Draw n indices with replacement n_boot times, average, read the two tail quantiles (along axis 0)."""
    idx = np.random.default_rng(seed).integers(0, x.shape[0], size=(n_boot, x.shape[0]))
    means = x[idx].mean(axis=1)
    return np.quantile(means, [(1 - confidence) / 2, (1 + confidence) / 2], axis=0)


def test_iqm_and_trimmed_iqm_by_hand() -> None:
    assert iqm([7, 0, 5, 1, 6, 2, 4, 3]) == pytest.approx(3.5)  # middle four of 0..7
    assert iqm([1, 2, 3, 4, 100]) == pytest.approx(0.3 * 2 + 0.4 * 3 + 0.3 * 4)  # fractional quartile weights
    assert iqm([0, 3, 6]) == pytest.approx(3.0)
    assert iqm([0.25]) == 0.25 and iqm([1, 3]) == pytest.approx(2.0)
    assert iqm_trimmed([1, 2, 3, 4, 100]) == pytest.approx(3.0)  # drops one whole value at each end
    for n in (4, 8, 12):  # the two definitions agree when n is a multiple of 4
        x = np.random.default_rng(n).random(n)
        assert iqm(x) == pytest.approx(iqm_trimmed(x))


def test_bootstrap_ci_is_the_textbook_percentile_bootstrap() -> None:
    rng = np.random.default_rng(3)
    for n in (2, 3, 5, 9):
        for seed in (0, 4):
            x = rng.random(n).round(2)
            got = bootstrap_ci(x, n_boot=2000, seed=seed)
            assert got == pytest.approx(tuple(textbook_percentile_ci(x, 2000, seed)), abs=1e-12)
    values = [0.6, 0.8, 1.0, 0.2, 0.9]
    low, high = bootstrap_ci(values)
    assert min(values) <= low < np.mean(values) < high <= max(values)
    assert bootstrap_ci(values) == (low, high)  # seeded: the same interval every call
    narrow = bootstrap_ci(values, confidence=0.5)
    assert low <= narrow[0] <= narrow[1] <= high
    assert bootstrap_ci([0.7]) == (0.7, 0.7) and bootstrap_ci([0.4, 0.4, 0.4]) == (0.4, 0.4)


def test_bootstrap_band_is_the_interval_at_every_step_with_the_seeds_resampled_together() -> None:
    x = np.random.default_rng(0).random((4, 6)).round(2)
    low, high = bootstrap_band(x, n_boot=500, seed=2)
    want = textbook_percentile_ci(x, 500, 2)
    np.testing.assert_allclose(low, want[0], atol=1e-12)
    np.testing.assert_allclose(high, want[1], atol=1e-12)
    one = bootstrap_band(x[:1])
    np.testing.assert_array_equal(one[0], x[0]) and np.testing.assert_array_equal(one[1], x[0])


def test_episode_bootstraps_keep_or_drop_the_pairing_as_named() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.random(80) < 0.7, rng.random(80) < 0.6
    diff, low, high = paired_bootstrap_diff(a, b, n_boot=2000, seed=0)
    d = a.astype(float) - b.astype(float)
    assert diff == pytest.approx(d.mean())
    assert (low, high) == pytest.approx(tuple(textbook_percentile_ci(d, 2000, 0)), abs=1e-12)
    u_diff, u_low, u_high = unpaired_bootstrap_diff(a, b, n_boot=2000, seed=0)
    assert u_diff == pytest.approx(diff) and u_low < diff < u_high
    same = a.copy()
    assert paired_bootstrap_diff(a, same, n_boot=200) == (0.0, 0.0, 0.0)  # no discordant episode: no spread
    assert paired_table(a, b)["both"] == int(np.sum(a & b)) and mcnemar_exact_p(a, same) == 1.0


def test_wilson_interval_and_comparison_of_methods() -> None:
    low, high = success_ci(7, 10)
    assert low < 0.7 < high and (low, high) == pytest.approx((0.3968, 0.8922), abs=1e-4)
    cmp = compare_methods([0.9, 0.8, 0.85], [0.5, 0.6, 0.55], seed=0)
    assert cmp["difference"] == pytest.approx(0.3) and cmp["difference_ci"][0] > 0
    assert cmp["p_improvement"] == 1.0 and cmp["welch_p"] < 0.01


def test_bad_input_gets_one_sentence() -> None:
    for call, message in ((lambda: iqm([]), "at least one finite score"),
                          (lambda: bootstrap_ci([0.1, float("nan")]), "at least one finite score"),
                          (lambda: bootstrap_ci([0.1], confidence=1.0), r"confidence=1.0 is not allowed"),
                          (lambda: bootstrap_ci([[0.1, 0.2]]), "flat sequence"),
                          (lambda: bootstrap_ci([0.1, 0.2], n_boot=0), r"n_boot=0 is not allowed"),
                          (lambda: bootstrap_band(np.zeros(3)), r"\(seeds, steps\)"),
                          (lambda: success_ci(11, 10), "at most episodes=10")):
        with pytest.raises(ValueError, match=message):
            call()


def test_one_implementation_of_each_statistic_everywhere() -> None:
    from ddpgfd_core import book

    for name in ("bootstrap_ci", "iqm"):
        assert getattr(results, name) is getattr(statistics, name)
    for name in statistics.__all__:
        assert getattr(book, name) is getattr(statistics, name), name


def test_the_normal_interval_is_center_plus_minus_z_se():
    from ddpgfd_core.analysis.statistics import normal_ci

    low, high = normal_ci(0.1, 0.05)
    assert (low, high) == pytest.approx((0.1 - 1.959964 * 0.05, 0.1 + 1.959964 * 0.05), abs=1e-6)
    assert normal_ci(0.3, 0.0) == (0.3, 0.3)
    with pytest.raises(ValueError, match="se=-1"):
        normal_ci(0.0, -1)
