"""The book's statistics: one home for what the chapters compute on seeds, episodes and p-values.

Intervals over seeds (``bootstrap_mean_ci``, a percentile bootstrap by ``scipy.stats.bootstrap``), a comparison of
two methods from one score per seed (``compare_methods``), one policy's success rate (``binomial_se``, the Wilson
interval ``success_ci``), two evaluations of one policy (``same_policy_test``, Fisher's exact test), many tests at
once (``holm_adjusted``, ``many_tests``), and two policies on the same episodes (``paired_table``,
``mcnemar_exact_p``, ``paired_bootstrap_diff`` and its unpaired twin). Chapters 06, 07 and 10 import them from
here; no chapter module imports another for them.
"""

from __future__ import annotations

import warnings
from typing import Any, Sequence

import numpy as np

from ddpgfd_core.book.runtime import check_int


def _scores(values: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.ndim < 1 or x.shape[-1] < 1 or not np.all(np.isfinite(x)):
        raise ValueError(f"{what} needs at least one finite score, got {np.asarray(values).tolist()!r}.")
    return x


def _check_confidence(confidence: float) -> None:
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) or not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence!r} is not allowed; use a number in (0, 1).")


def bootstrap_mean_ci(values: Sequence[float], confidence: float = 0.95, n_resamples: int = 10_000,
                      seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean of ``values`` (one score per seed), by ``scipy.stats.bootstrap``.

    Identical values give (v, v). The generator is ``numpy.random.default_rng(seed)``."""
    from scipy import stats

    x = _scores(values, "bootstrap_mean_ci")
    _check_confidence(confidence)
    check_int("n_resamples", n_resamples, 1)
    if np.ptp(x) == 0:
        return float(x[0]), float(x[0])
    res = stats.bootstrap((x,), np.mean, confidence_level=confidence, n_resamples=n_resamples,
                          method="percentile", rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def probability_of_improvement(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray,
                               axis: int = -1) -> np.ndarray | float:
    """P(X > Y) for a random seed of each method, ties counted half: the Mann-Whitney U statistic over n_x n_y
    (rliable's ``probability_of_improvement`` for one task). Vectorised along ``axis`` for the bootstrap."""
    a = np.moveaxis(np.asarray(x, float), axis, -1)
    b = np.moveaxis(np.asarray(y, float), axis, -1)
    gt = (a[..., :, None] > b[..., None, :]).mean(axis=(-2, -1))
    eq = (a[..., :, None] == b[..., None, :]).mean(axis=(-2, -1))
    out = gt + 0.5 * eq
    return float(out) if np.ndim(out) == 0 else out


def compare_methods(x: Sequence[float], y: Sequence[float], confidence: float = 0.95, n_resamples: int = 10_000,
                    seed: int = 0) -> dict[str, Any]:
    """Method X against method Y from one score per seed, with scipy: the difference of means and its percentile
    bootstrap CI (seeds resampled independently per method), the probability of improvement and its CI, Welch's
    t-test, the Mann-Whitney test, and the paired versions when both have the same number of scores (the i-th
    of ``x`` paired with the i-th of ``y``; :func:`paired_scores` picks the seeds both methods ran)."""
    from scipy import stats

    a, b = _scores(x, "compare_methods"), _scores(y, "compare_methods")
    _check_confidence(confidence)
    kw = dict(confidence_level=confidence, n_resamples=n_resamples, method="percentile")
    diff = stats.bootstrap((a, b), lambda u, v, axis=-1: u.mean(axis) - v.mean(axis),
                           rng=np.random.default_rng(seed), **kw).confidence_interval
    poi = stats.bootstrap((a, b), probability_of_improvement, rng=np.random.default_rng(seed),
                          **kw).confidence_interval
    out: dict[str, Any] = {
        "mean_x": float(a.mean()), "mean_y": float(b.mean()), "difference": float(a.mean() - b.mean()),
        "difference_ci": (float(diff.low), float(diff.high)),
        "p_improvement": probability_of_improvement(a, b), "p_improvement_ci": (float(poi.low), float(poi.high)),
        "mannwhitney_p": float(stats.mannwhitneyu(a, b).pvalue),
    }
    if a.size == b.size:
        d = a - b
        paired = stats.bootstrap((d,), np.mean, rng=np.random.default_rng(seed), **kw).confidence_interval
        out.update(paired_differences=d, paired_ci=(float(paired.low), float(paired.high)))
    with warnings.catch_warnings():  # scipy warns that a t-test on identical scores (a method at 0 % on every
        # seed, or 2 % twice) loses precision; its p is then not to be read, and the warning would only clutter a page
        warnings.filterwarnings("ignore", "Precision loss occurred", RuntimeWarning)
        out["welch_p"] = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
        if a.size == b.size:
            out["paired_t_p"] = float(stats.ttest_rel(a, b).pvalue)
    return out


def binomial_se(p: float | np.ndarray, episodes: int | np.ndarray) -> np.ndarray | float:
    """Standard error of a success rate measured on ``episodes`` independent episodes: sqrt(p (1 - p) / n)."""
    out = np.sqrt(np.asarray(p, float) * (1.0 - np.asarray(p, float)) / np.asarray(episodes, float))
    return float(out) if np.ndim(out) == 0 else out


def success_ci(successes: int, episodes: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of one policy's success rate (``scipy.stats.binomtest``)."""
    from scipy import stats

    check_int("episodes", episodes, 1)
    check_int("successes", successes, 0)
    if successes > episodes:
        raise ValueError(f"successes={successes} is not allowed; use at most episodes={episodes}.")
    ci = stats.binomtest(successes, episodes).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def same_policy_test(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Two-sided p-value of Fisher's exact test that two evaluations, (successes, episodes) each, measure the
    same success rate (``scipy.stats.fisher_exact``)."""
    from scipy import stats

    (ka, na), (kb, nb) = a, b
    return float(stats.fisher_exact([[ka, na - ka], [kb, nb - kb]]).pvalue)


def holm_adjusted(p_values: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values (in the input's order): sort the m p-values, multiply the k-th smallest by
    m - k + 1 (k from 1), carry the running maximum up so that the order is kept, cap at 1. Rejecting where the
    adjusted p is below alpha keeps the chance of any false claim among the m tests below alpha."""
    p = np.asarray(p_values, float)
    if p.ndim != 1 or len(p) == 0 or np.any((p < 0) | (p > 1)):
        raise ValueError(f"p_values={list(p_values)!r} is not allowed; give one or more p-values in [0, 1].")
    order = np.argsort(p)
    m = len(p)
    adjusted = np.minimum(1.0, np.maximum.accumulate(p[order] * (m - np.arange(m))))
    out = np.empty(m)
    out[order] = adjusted
    return out


def many_tests(p_values: Sequence[float], alpha: float = 0.05) -> dict[str, Any]:
    """What a list of p-values from tests made at once says: how many (``m``), how many fall below ``alpha``, how
    many would by chance alone if no null hypothesis were false (``m * alpha``, the expected number), the smallest
    p, and the same after Holm's correction (``holm_adjusted``)."""
    adjusted = holm_adjusted(p_values)
    p = np.asarray(p_values, float)
    return {"m": len(p), "alpha": alpha, "below": int(np.sum(p < alpha)), "expected_by_chance": len(p) * alpha,
            "smallest": float(p.min()), "smallest_adjusted": float(adjusted.min()),
            "below_adjusted": int(np.sum(adjusted < alpha))}


def _paired(a: Sequence[bool], b: Sequence[bool]) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(a, bool), np.asarray(b, bool)
    if x.shape != y.shape or x.ndim != 1 or not len(x):
        raise ValueError(f"paired outcomes need two equally long, non-empty sequences; got {x.shape} and {y.shape}.")
    return x, y


def paired_table(a: Sequence[bool], b: Sequence[bool]) -> dict[str, int]:
    """The 2 x 2 table of two policies on the same episodes: both succeed, only A, only B, neither."""
    x, y = _paired(a, b)
    return {"both": int(np.sum(x & y)), "only A": int(np.sum(x & ~y)), "only B": int(np.sum(~x & y)),
            "neither": int(np.sum(~x & ~y))}


def mcnemar_exact_p(a: Sequence[bool], b: Sequence[bool]) -> float:
    """McNemar's exact test of two policies on the same episodes: two-sided binomial test of the discordant pairs
    (episodes only one of them solved) against a fair coin; 1.0 when no pair is discordant."""
    from scipy.stats import binomtest

    t = paired_table(a, b)
    n = t["only A"] + t["only B"]
    return 1.0 if n == 0 else float(binomtest(t["only A"], n, 0.5).pvalue)


def paired_bootstrap_diff(a: Sequence[bool], b: Sequence[bool], n_boot: int = 10_000, confidence: float = 0.95,
                          seed: int = 0) -> tuple[float, float, float]:
    """(rate of A - rate of B, low, high): percentile bootstrap that resamples *episodes*, each with both policies'
    outcomes on it, so the pairing is kept."""
    x, y = _paired(a, b)
    check_int("n_boot", n_boot, 100)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence!r} is not allowed; use a number between 0 and 1.")
    d = x.astype(float) - y.astype(float)
    idx = np.random.default_rng(seed).integers(0, len(d), size=(n_boot, len(d)))
    means = d[idx].mean(axis=1)
    tail = 100 * (1 - confidence) / 2
    return float(d.mean()), float(np.percentile(means, tail)), float(np.percentile(means, 100 - tail))


def unpaired_bootstrap_diff(a: Sequence[bool], b: Sequence[bool], n_boot: int = 10_000, confidence: float = 0.95,
                            seed: int = 0) -> tuple[float, float, float]:
    """The same difference with the pairing thrown away: A's and B's episodes resampled independently."""
    x, y = _paired(a, b)
    check_int("n_boot", n_boot, 100)
    rng = np.random.default_rng(seed)
    ma = x.astype(float)[rng.integers(0, len(x), size=(n_boot, len(x)))].mean(axis=1)
    mb = y.astype(float)[rng.integers(0, len(y), size=(n_boot, len(y)))].mean(axis=1)
    tail = 100 * (1 - confidence) / 2
    diff = ma - mb
    return float(x.mean() - y.mean()), float(np.percentile(diff, tail)), float(np.percentile(diff, 100 - tail))


__all__ = ["binomial_se", "bootstrap_mean_ci", "compare_methods", "holm_adjusted", "many_tests", "mcnemar_exact_p", "paired_bootstrap_diff", "paired_table", "probability_of_improvement", "same_policy_test", "success_ci", "unpaired_bootstrap_diff"]
