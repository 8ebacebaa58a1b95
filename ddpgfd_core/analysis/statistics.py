"""Every statistic the project computes, in one place, on ``scipy.stats``: what the tables (``analysis.results``),
the benchmarks and the book's chapters report about seeds, episodes and p-values.

- over seeds: ``bootstrap_ci`` (percentile bootstrap of the mean, ``scipy.stats.bootstrap``) and its pointwise
  version for learning curves (``bootstrap_band``), the interquartile mean (``iqm``, and scipy's ``trim_mean``
  variant ``iqm_trimmed``), two methods compared (``compare_methods``: difference of means, probability of
  improvement, Welch, Mann-Whitney, paired versions);
- one policy's success rate: ``binomial_se``, the Wilson interval ``success_ci``, the normal interval ``normal_ci``; two evaluations of one policy:
  ``same_policy_test`` (Fisher's exact test);
- many tests at once: ``holm_adjusted``, ``many_tests``;
- two policies on the same episodes: ``paired_table``, ``mcnemar_exact_p``, ``paired_bootstrap_diff`` and its
  unpaired twin.

Every function that resamples takes a ``seed`` (generator ``numpy.random.default_rng(seed)``), so the same inputs
give the same interval. scipy is imported inside the functions, so importing this module stays light.
"""

from __future__ import annotations

import warnings
from typing import Any, Callable, Sequence

import numpy as np


def _scores(values: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.ndim < 1 or x.shape[-1] < 1 or not np.all(np.isfinite(x)):
        raise ValueError(f"{what} needs at least one finite score, got {np.asarray(values).tolist()!r}.")
    return x


def _check_confidence(confidence: float) -> None:
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) or not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence!r} is not allowed; use a number in (0, 1).")


def _check_int(name: str, value: Any, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name}={value!r} is not allowed; use an integer >= {low}.")


def check_bootstrap(confidence: float, n_boot: int) -> None:
    """The arguments every bootstrap here takes, checked before any work (``aggregate`` calls it first)."""
    _check_confidence(confidence)
    _check_int("n_boot", n_boot, 1)


def _difference_of_means(u: np.ndarray, v: np.ndarray, axis: int = -1) -> np.ndarray:
    return u.mean(axis) - v.mean(axis)


def _percentile_ci(samples: tuple[np.ndarray, ...], statistic: Callable[..., np.ndarray], confidence: float,
                   n_boot: int, seed: int, axis: int = 0) -> tuple[Any, Any]:
    """``scipy.stats.bootstrap``'s percentile interval of ``statistic`` (vectorised, resampling along ``axis``)."""
    from scipy import stats

    ci = stats.bootstrap(samples, statistic, axis=axis, confidence_level=confidence, n_resamples=n_boot,
                         method="percentile", rng=np.random.default_rng(seed)).confidence_interval
    low, high = np.asarray(ci.low, float), np.asarray(ci.high, float)
    return (float(low), float(high)) if low.ndim == 0 else (low, high)


# ------------------------------------------------------------------------------------------------- over seeds
def bootstrap_ci(values: Sequence[float], confidence: float = 0.95, n_boot: int = 10_000,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (e.g. one final success rate per seed).

    ``scipy.stats.bootstrap`` draws ``n_boot`` resamples of the values with replacement, takes each resample's
    mean, and returns the ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` quantiles of those means. Values
    that are all equal (one value among them) give ``(v, v)``. With few seeds the interval is narrow-biased: it
    cannot reach beyond the observed values, and with three seeds it is nearly their range."""
    x = _scores(values, "bootstrap_ci")
    if x.ndim != 1:
        raise ValueError(f"bootstrap_ci needs one score per seed in a flat sequence, got shape {x.shape}.")
    check_bootstrap(confidence, n_boot)
    if np.ptp(x) == 0:
        return float(x[0]), float(x[0])
    return _percentile_ci((x,), np.mean, confidence, n_boot, seed)


def bootstrap_band(values: np.ndarray, confidence: float = 0.95, n_boot: int = 2000,
                   seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``bootstrap_ci`` at every column of ``values`` (seeds, steps) at once, the seeds resampled together: the
    pointwise band of a learning curve. One seed gives its own curve as both edges."""
    x = _scores(values, "bootstrap_band")
    if x.ndim != 2:
        raise ValueError(f"bootstrap_band needs an array (seeds, steps), got shape {x.shape}.")
    check_bootstrap(confidence, n_boot)
    if x.shape[0] == 1 or np.all(np.ptp(x, axis=0) == 0):
        return x.mean(axis=0), x.mean(axis=0)
    return _percentile_ci((x,), np.mean, confidence, n_boot, seed)


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50 % of ``values`` (Agarwal et al., 2021), by its definition.

    Computed as twice the integral of the empirical quantile function over [0.25, 0.75]: the i-th smallest of n
    values covers the probability interval [i/n, (i+1)/n] and is weighted by its overlap with [0.25, 0.75], so
    values straddling a quartile count fractionally. When n is a multiple of 4 this equals ``iqm_trimmed``
    (``scipy.stats.trim_mean(values, 0.25)``, rliable's IQM); otherwise trim_mean drops floor(n/4) whole values
    from each end instead, which for the 3 and 5 seeds of the tables would be the plain mean and a 3-of-5 mean.
    For example n = 5 weights the 2nd, 3rd and 4th values 0.3, 0.4, 0.3; n = 1 and n = 2 give the plain mean."""
    x = np.sort(_scores(values, "iqm"))
    if x.ndim != 1:
        raise ValueError(f"iqm needs one score per seed in a flat sequence, got shape {x.shape}.")
    n = x.size
    lo = np.arange(n) / n
    hi = np.arange(1, n + 1) / n
    weights = np.clip(np.minimum(hi, 0.75) - np.maximum(lo, 0.25), 0.0, None) / 0.5
    return float(np.dot(weights, x))


def iqm_trimmed(values: Sequence[float]) -> float:
    """The interquartile mean as rliable computes it: ``scipy.stats.trim_mean(values, 0.25)`` (drops floor(n/4)
    values from each end, averages the rest; n < 4 drops nothing)."""
    from scipy import stats

    return float(stats.trim_mean(_scores(values, "iqm_trimmed"), 0.25))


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
    diff = _percentile_ci((a, b), _difference_of_means, confidence, n_resamples, seed)
    poi = _percentile_ci((a, b), probability_of_improvement, confidence, n_resamples, seed)
    out: dict[str, Any] = {
        "mean_x": float(a.mean()), "mean_y": float(b.mean()), "difference": float(a.mean() - b.mean()),
        "difference_ci": diff,
        "p_improvement": probability_of_improvement(a, b), "p_improvement_ci": poi,
        "mannwhitney_p": float(stats.mannwhitneyu(a, b).pvalue),
    }
    if a.size == b.size:
        d = a - b
        out.update(paired_differences=d, paired_ci=_percentile_ci((d,), np.mean, confidence, n_resamples, seed))
    with warnings.catch_warnings():  # scipy warns that a t-test on identical scores (a method at 0 % on every
        # seed, or 2 % twice) loses precision; its p is then not to be read, and the warning would only clutter a page
        warnings.filterwarnings("ignore", "Precision loss occurred", RuntimeWarning)
        out["welch_p"] = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
        if a.size == b.size:
            out["paired_t_p"] = float(stats.ttest_rel(a, b).pvalue)
    return out


# ---------------------------------------------------------------------------------- one policy, episodes
def binomial_se(p: float | np.ndarray, episodes: int | np.ndarray) -> np.ndarray | float:
    """Standard error of a success rate measured on ``episodes`` independent episodes: sqrt(p (1 - p) / n)."""
    out = np.sqrt(np.asarray(p, float) * (1.0 - np.asarray(p, float)) / np.asarray(episodes, float))
    return float(out) if np.ndim(out) == 0 else out


def normal_ci(center: float, se: float, confidence: float = 0.95) -> tuple[float, float]:
    """The normal-approximation interval center -/+ z se, z the ``(1 + confidence) / 2`` quantile of the standard
    normal (``scipy.stats.norm.ppf``; 1.96 at 95 %): for a mean of many independent episodes, whose standard error
    ``se`` is known from their binomial variances."""
    from scipy import stats

    _check_confidence(confidence)
    if not np.isfinite(se) or se < 0:
        raise ValueError(f"se={se!r} is not allowed; use a finite standard error >= 0.")
    half = float(stats.norm.ppf((1.0 + confidence) / 2.0)) * float(se)
    return float(center) - half, float(center) + half


def success_ci(successes: int, episodes: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of one policy's success rate (``scipy.stats.binomtest``)."""
    from scipy import stats

    _check_int("episodes", episodes, 1)
    _check_int("successes", successes, 0)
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


# --------------------------------------------------------------------------------------- many tests at once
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


# ------------------------------------------------------------------------- two policies on the same episodes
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
    """(rate of A - rate of B, low, high): percentile bootstrap (``scipy.stats.bootstrap``) that resamples
    *episodes*, each with both policies' outcomes on it, so the pairing is kept."""
    x, y = _paired(a, b)
    _check_int("n_boot", n_boot, 100)
    _check_confidence(confidence)
    d = x.astype(float) - y.astype(float)
    low, high = _percentile_ci((d,), lambda u, axis=-1: u.mean(axis), confidence, n_boot, seed)
    return float(d.mean()), low, high


def unpaired_bootstrap_diff(a: Sequence[bool], b: Sequence[bool], n_boot: int = 10_000, confidence: float = 0.95,
                            seed: int = 0) -> tuple[float, float, float]:
    """The same difference with the pairing thrown away: A's and B's episodes resampled independently."""
    x, y = _paired(a, b)
    _check_int("n_boot", n_boot, 100)
    _check_confidence(confidence)
    low, high = _percentile_ci((x.astype(float), y.astype(float)), _difference_of_means, confidence, n_boot, seed)
    return float(x.mean() - y.mean()), low, high


__all__ = ["binomial_se", "bootstrap_band", "bootstrap_ci", "check_bootstrap", "compare_methods", "holm_adjusted", "iqm", "iqm_trimmed",
           "many_tests", "mcnemar_exact_p", "normal_ci", "paired_bootstrap_diff", "paired_table", "probability_of_improvement",
           "same_policy_test", "success_ci", "unpaired_bootstrap_diff"]
