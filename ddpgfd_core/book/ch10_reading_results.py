"""Chapter 10 (``notebooks/10_reading_results.ipynb``): reading RL results.

The project's own results (``data/results/``) read with the statistics of Agarwal et al. 2021 and Henderson et al.
2018: seeds as the unit of replication, percentile bootstrap CIs over seeds (``scipy.stats.bootstrap``), the
interquartile mean, the probability of improvement, binomial errors of a success rate, and simulations of how many
seeds a claimed gap needs. The statistics come from scipy (``scipy.stats.bootstrap``, ``trim_mean``,
``mannwhitneyu``, ``binomtest``, ``fisher_exact``); this module only reads the files, shapes the simulations and
draws the figures. scipy is imported inside the functions, so ``from ddpgfd_core import book`` stays light.

A *score* here is a success rate in [0, 1]: one per seed (a run's final test on 100 episodes, or its last periodic
evaluation on 20). The simulations draw each seed's true success rate from a normal distribution around the
method's mean (clipped to [0, 1]) and then its final test from a binomial distribution over the test episodes.
"""

from __future__ import annotations

import csv
import glob
import itertools
import json
import math
import os
import warnings
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck
from ddpgfd_core.book.runtime import BUFFER_5E4_DIR, RESULTS_DIR, ROOT, check_int, entry_finished, entry_progress
from ddpgfd_core.analysis.statistics import _check_confidence, _scores, binomial_se, bootstrap_ci, iqm_trimmed
from ddpgfd_core.run.runs import FINAL_TEST_NAME, read_final_test

READ_DIR = BUFFER_5E4_DIR
"""What the chapter reads by default: the rerun with the fidelity fixes and the 5e4-slot replay buffer
(``summary.json`` and ``curves.csv`` of pick-and-place, ours with 3 seeds against rainbow_ddpg with 5): the chapter's
statistics are worked on those runs; the whole-run buffer's Table 1 is chapter 06's."""
CHECKPOINTS_DIR = os.path.join(ROOT, "data", "checkpoints")
COMPARED = ("ours", "rainbow_ddpg")
RULES = ("cis_apart", "difference")
"""How a simulated comparison "claims" a gap: the two methods' 95 % CIs do not overlap (``cis_apart``), or the
95 % CI of the difference of means excludes 0 (``difference``)."""


# ------------------------------------------------------------------------------------------------------ reading
@dataclass(frozen=True)
class MethodRuns:
    """One method's seeds in a ``summary.json`` (``results.aggregate``), as fractions."""

    method: str
    seeds: tuple[int, ...]
    folders: tuple[str, ...]
    final_test: np.ndarray
    """Each seed's last checkpoint on ``test_episodes`` new episodes."""
    last_eval: np.ndarray
    """Each seed's last periodic evaluation (the tables' "reproduced" column)."""
    test_episodes: int


@dataclass(frozen=True)
class ResultSet:
    """The runs of one task and observation mode in a ``summary.json``, and where the file came from."""

    path: str
    task: str
    obs: str
    runs: dict[str, MethodRuns]
    provenance: dict[str, Any] = field(default_factory=dict)
    unfinished: tuple[str, ...] = ()
    """Every entry of the file still in progress (any task; ``entry_progress`` lines): read, never compared."""


def read_summary(path: str | None = None, task: str = "pick_and_place", obs: str = "state",
                 methods: Sequence[str] = COMPARED) -> ResultSet:
    """The final tests and last evaluations of ``methods`` in a ``summary.json`` (default: ``READ_DIR``).

    Only finished entries are read (every seed at its step budget and final-tested, ``entry_finished``); asking
    for one still in progress is an error, and the file's entries in progress are listed in ``unfinished``. The
    methods may have different numbers of seeds."""
    path = path or os.path.join(READ_DIR, "summary.json")
    if not os.path.isfile(path):
        raise ValueError(f"{path!r} does not exist; the results come from `python -m ddpgfd_core sweep "
                         f"--aggregate-only --out <sweep folder> --results <folder>`.")
    with open(path) as f:
        record = json.load(f)
    entries = record.get("entries", [])
    runs = {}
    for method in methods:
        found = [e for e in entries if (e["task"], e["method"], e["obs"], e["action_dims"])
                 == (task, method, obs, 5)]
        if not found or not found[0].get("final_test"):
            raise ValueError(f"{path!r} has no final-tested entry for task={task!r}, method={method!r}, "
                             f"obs={obs!r} (5-D actions).")
        e = found[0]
        if not entry_finished(e):
            raise ValueError(f"{path!r}: the entry for task={task!r}, method={method!r}, obs={obs!r} is still in "
                             f"progress ({entry_progress(e)}); only finished runs are compared.")
        runs[method] = MethodRuns(method=method, seeds=tuple(e["seeds"]), folders=tuple(e["folders"]),
                                  final_test=np.asarray(e["final_test"], float),
                                  last_eval=np.asarray(e["final_success"], float),
                                  test_episodes=int(record.get("final_test_episodes", 100)))
    keep = ("command", "commit", "machine", "created", "final_test_episodes", "final_test_seed_offset")
    return ResultSet(path=path, task=task, obs=obs, runs=runs, provenance={k: record.get(k) for k in keep},
                     unfinished=tuple(entry_progress(e) for e in entries if not entry_finished(e)))


def paired_scores(results: ResultSet, x: str = "ours", y: str = "rainbow_ddpg") -> tuple[tuple[int, ...], np.ndarray,
                                                                                         np.ndarray]:
    """The seeds both ``x`` and ``y`` ran, in order, and each one's final test under each method: the pairs of a
    paired comparison (seed s of both is tested on the same scenes). Seeds only one method ran are left out."""
    a, b = results.runs[x], results.runs[y]
    common = tuple(s for s in a.seeds if s in b.seeds)
    if not common:
        raise ValueError(f"{x!r} (seeds {list(a.seeds)}) and {y!r} (seeds {list(b.seeds)}) share no seed to pair.")
    return (common, np.array([a.final_test[a.seeds.index(s)] for s in common]),
            np.array([b.final_test[b.seeds.index(s)] for s in common]))


def read_curves(path: str | None = None, task: str = "pick_and_place", obs: str = "state",
                methods: Sequence[str] = COMPARED, runs: ResultSet | None = None
                ) -> dict[tuple[str, int], dict[str, np.ndarray]]:
    """Every periodic evaluation of ``curves.csv`` (``results.write_curves_csv``) with 5-D actions, per (method,
    seed): arrays ``env_steps``, ``success_rate``, ``eval_episodes`` and ``wall_s``, in training order.

    ``runs``: a :func:`read_summary` result; then only the seeds it holds (finished runs) are kept, so a seed still
    training, whose curve is in the file too, never joins them."""
    path = path or os.path.join(READ_DIR, "curves.csv")
    if not os.path.isfile(path):
        raise ValueError(f"{path!r} does not exist; `results.aggregate` writes it beside summary.json.")
    keep = None if runs is None else {(m, s) for m, r in runs.runs.items() for s in r.seeds}
    rows: dict[tuple[str, int], list[dict[str, str]]] = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            key = (r["method"], int(r["seed"]))
            if (r["task"] == task and r["obs"] == obs and r["method"] in methods and r.get("action_dims", "5") == "5"
                    and (keep is None or key in keep)):
                rows.setdefault(key, []).append(r)
    if not rows:
        raise ValueError(f"{path!r} has no rows for task={task!r}, obs={obs!r}, methods={list(methods)!r}.")
    out = {}
    for key in sorted(rows):
        rs = sorted(rows[key], key=lambda r: int(r["env_steps"]))
        out[key] = {name: np.array([float(r[name]) for r in rs]) for name in ("env_steps", "success_rate",
                                                                             "eval_episodes", "wall_s")}
    return out


def policy_rechecks(results_dir: str = RESULTS_DIR, checkpoints_dir: str = CHECKPOINTS_DIR) -> list[dict[str, Any]]:
    """Each shipped policy's re-evaluation (``policies.json``) beside the final test of the run it was exported
    from, where the results files hold that final test.

    The run is found from the policy's manifest: by the checkpoint's sha256 in a ``learning_*.json`` final test or
    an archived run's ``final_test.json`` (``data/runs/``), or by its run folder in a sweep ``summary.json`` (whose
    final tests do not record a sha256). Rows: ``file``,
    ``method``, ``obs``, ``recheck`` and ``final_test`` as (successes, episodes), ``matched_by``, ``source``,
    ``eval_s`` (the re-evaluation's wall-clock seconds) and ``recheck_seed`` (its evaluation seed).
    """
    with open(os.path.join(results_dir, "policies.json")) as f:
        policies = json.load(f)
    by_sha: dict[str, tuple[int, int, str]] = {}
    for name in sorted(os.listdir(results_dir)):
        if name.startswith("learning_") and name.endswith(".json"):
            with open(os.path.join(results_dir, name)) as f:
                record = json.load(f)
            for seed, final in record.get("final", {}).items():
                test = final.get("final_test") or {}
                if test.get("checkpoint_sha256"):
                    by_sha[test["checkpoint_sha256"]] = (round(test["success_rate"] * test["episodes"]),
                                                         int(test["episodes"]), f"data/results/{name}, seed {seed}")
    archive = os.path.join(os.path.dirname(os.path.abspath(results_dir)), "runs")  # data/runs: archived runs
    for path in sorted(glob.glob(os.path.join(archive, "**", FINAL_TEST_NAME), recursive=True)):
        test = read_final_test(os.path.dirname(path)) or {}
        if test.get("checkpoint_sha256"):
            by_sha[test["checkpoint_sha256"]] = (round(test["success_rate"] * test["episodes"]),
                                                 int(test["episodes"]), os.path.relpath(path, ROOT))
    by_folder: dict[str, tuple[int, int, str]] = {}
    for sub in ("", "fidelity_5e4_buffer", "fidelity"):
        path = os.path.join(results_dir, sub, "summary.json")
        if not os.path.isfile(path):
            continue
        with open(path) as f:
            record = json.load(f)
        n = int(record.get("final_test_episodes", 100))
        for e in record.get("entries", []):
            for folder, test in zip(e["folders"], e.get("final_test") or []):
                if test is not None:
                    by_folder[f"{record['root']}/{folder}"] = (round(test * n), n,
                                                               os.path.relpath(path, ROOT))
    rows = []
    for p in policies["policies"]:
        with open(os.path.join(checkpoints_dir, p["file"] + ".manifest.json")) as f:
            manifest = json.load(f)
        if manifest.get("source_sha256") in by_sha:
            k, n, source = by_sha[manifest["source_sha256"]]
            matched = "checkpoint sha256"
        elif os.path.dirname(manifest.get("source_checkpoint", "")) in by_folder:
            k, n, source = by_folder[os.path.dirname(manifest["source_checkpoint"])]
            matched = "run folder"
        else:
            continue
        rows.append({"file": p["file"], "method": p["method"], "obs": p["obs"],
                     "recheck": (round(p["success_rate"] * p["episodes"]), int(p["episodes"])),
                     "final_test": (k, n), "matched_by": matched, "source": source,
                     "eval_s": p.get("eval_s"), "recheck_seed": policies.get("seed")})
    return rows


# ------------------------------------------------------------------------------------------------- statistics
def exact_bootstrap(values: Sequence[float]) -> list[tuple[float, float]]:
    """Every possible bootstrap resample of a few ``values`` (n <= 7), enumerated instead of drawn: the distinct
    resample means and the probability of each, as (mean, probability) sorted by mean."""
    x = _scores(values, "exact_bootstrap")
    n = x.size
    if n > 7:
        raise ValueError(f"exact_bootstrap enumerates n^n resamples; n={n} is too many, use at most 7.")
    counts: Counter[float] = Counter()
    for idx in itertools.product(range(n), repeat=n):
        counts[round(float(x[list(idx)].mean()), 12)] += 1
    return [(m, c / n**n) for m, c in sorted(counts.items())]


def exact_percentile_ci(values: Sequence[float], confidence: float = 0.95) -> tuple[float, float]:
    """The percentile bootstrap CI with no Monte-Carlo error: quantiles of the exact bootstrap distribution
    (the smallest mean whose cumulative probability reaches each tail level)."""
    _check_confidence(confidence)
    dist = exact_bootstrap(values)
    means = np.array([m for m, _ in dist])
    cum = np.cumsum([p for _, p in dist])
    tail = (1.0 - confidence) / 2.0
    low = means[np.searchsorted(cum, tail - 1e-12)]
    high = means[np.searchsorted(cum, 1.0 - tail - 1e-12)]
    return float(low), float(high)


def seed_spread(final_tests: Sequence[Sequence[float]], episodes: int) -> float:
    """The between-seed standard deviation of the *true* success rate, pooled over methods: each method's sample
    variance across seeds (ddof = 1) minus the binomial variance its test episodes add, averaged with weights
    n - 1 (the pooled variance: a method with more seeds counts more), square-rooted (0 when the episodes explain
    all of it)."""
    check_int("episodes", episodes, 1)
    parts, weights = [], []
    for scores in final_tests:
        x = _scores(scores, "seed_spread")
        if x.size < 2:
            raise ValueError("seed_spread needs at least two seeds per method.")
        parts.append(x.var(ddof=1) - float(np.mean(x * (1 - x))) / episodes)
        weights.append(x.size - 1)
    return float(math.sqrt(max(float(np.average(parts, weights=weights)), 0.0)))


def evaluation_swing(curves: dict[tuple[str, int], dict[str, np.ndarray]], last: int = 5) -> list[dict[str, Any]]:
    """For each run: the mean, standard deviation (ddof = 1) and range of its last ``last`` periodic evaluations,
    and the binomial standard error one evaluation of that many episodes would have at that mean."""
    check_int("last", last, 2)
    rows = []
    for (method, seed), c in curves.items():
        tail, episodes = c["success_rate"][-last:], int(c["eval_episodes"][-1])
        rows.append({"method": method, "seed": seed, "steps": (int(c["env_steps"][-last]), int(c["env_steps"][-1])),
                     "mean": float(tail.mean()), "sd": float(tail.std(ddof=1)), "range": float(np.ptp(tail)),
                     "binomial_se": binomial_se(float(tail.mean()), episodes), "episodes": episodes})
    return rows


def mean_se(spread: float, p: float, episodes: int | np.ndarray, n_seeds: int | np.ndarray) -> np.ndarray | float:
    """Standard error of a method's mean final test over ``n_seeds`` seeds of ``episodes`` test episodes each, when
    seeds differ by ``spread`` (sd) around ``p``: sqrt((spread^2 + p (1 - p) / episodes) / n_seeds)."""
    var = spread**2 + p * (1 - p) / np.asarray(episodes, float)
    out = np.sqrt(var / np.asarray(n_seeds, float))
    return float(out) if np.ndim(out) == 0 else out


# ------------------------------------------------------------------------------------------------- simulations
def _check_rate(name: str, value: float, low: float = 0.0, high: float = 1.0) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
        raise ValueError(f"{name}={value!r} is not allowed; use a number in [{low:g}, {high:g}].")


def simulate_scores(mean: float, spread: float, *, n_seeds: int, episodes: int, trials: int,
                    rng: np.random.Generator) -> np.ndarray:
    """``trials`` x ``n_seeds`` simulated final tests: each seed's true rate ~ N(mean, spread) clipped to [0, 1],
    its score ~ Binomial(episodes, rate) / episodes."""
    rate = np.clip(rng.normal(mean, spread, size=(trials, n_seeds)), 0.0, 1.0)
    return rng.binomial(episodes, rate) / episodes


def true_mean(mean: float, spread: float) -> float:
    """The expected score of the model above: the mean of N(mean, spread) clipped to [0, 1]."""
    from scipy import stats

    if spread == 0:
        return float(min(max(mean, 0.0), 1.0))
    a, b = (0 - mean) / spread, (1 - mean) / spread
    inside = stats.norm.cdf(b) - stats.norm.cdf(a)
    mid = stats.truncnorm.mean(a, b, loc=mean, scale=spread) if inside > 0 else 0.0
    return float(inside * mid + stats.norm.sf(b))


def _batched_ci(x: np.ndarray, confidence: float, n_resamples: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Percentile bootstrap CIs of the mean of each row of ``x`` (one call of ``scipy.stats.bootstrap``)."""
    from scipy import stats

    ci = stats.bootstrap((x,), np.mean, axis=-1, confidence_level=confidence, n_resamples=n_resamples,
                         method="percentile", rng=rng, batch=200).confidence_interval
    flat = np.ptp(x, axis=-1) == 0  # identical scores: scipy returns NaN, the interval is the point
    return np.where(flat, x[..., 0], ci.low), np.where(flat, x[..., 0], ci.high)


def claim_rates(n_seeds: int = 3, gap: float = 0.10, *, spread: float = 0.10, episodes: int = 100, base: float = 0.74,
                trials: int = 400, n_resamples: int = 1000, confidence: float = 0.95, seed: int = 0) -> dict[str, Any]:
    """How often a comparison of two methods whose true means differ by ``gap`` *claims* a difference, over
    ``trials`` simulated experiments of ``n_seeds`` seeds each (method A at ``base - gap / 2``, B at
    ``base + gap / 2``; ``spread`` between seeds, ``episodes`` per final test).

    Returns the rate under each rule of ``RULES`` and the simulated CIs of the first experiments (for plots).
    """
    from scipy import stats

    check_int("n_seeds", n_seeds, 2)
    check_int("episodes", episodes, 1)
    check_int("trials", trials, 1)
    check_int("n_resamples", n_resamples, 1)
    _check_rate("gap", gap)
    _check_rate("spread", spread, 0.0, 0.5)
    _check_rate("base", base)
    _check_confidence(confidence)
    rng = np.random.default_rng(seed)
    a = simulate_scores(base - gap / 2, spread, n_seeds=n_seeds, episodes=episodes, trials=trials, rng=rng)
    b = simulate_scores(base + gap / 2, spread, n_seeds=n_seeds, episodes=episodes, trials=trials, rng=rng)
    a_low, a_high = _batched_ci(a, confidence, n_resamples, rng)
    b_low, b_high = _batched_ci(b, confidence, n_resamples, rng)
    apart = (b_low > a_high) | (a_low > b_high)
    d = stats.bootstrap((b, a), lambda u, v, axis=-1: u.mean(axis) - v.mean(axis), axis=-1,
                        confidence_level=confidence, n_resamples=n_resamples, method="percentile", rng=rng,
                        batch=200).confidence_interval
    d_low = np.nan_to_num(d.low, nan=0.0)
    d_high = np.nan_to_num(d.high, nan=0.0)
    excludes = (d_low > 0) | (d_high < 0)
    keep = min(trials, 30)
    return {"n_seeds": n_seeds, "gap": gap, "spread": spread, "episodes": episodes, "base": base, "trials": trials,
            "cis_apart": float(apart.mean()), "difference": float(excludes.mean()),
            "examples": {"a": (a.mean(-1)[:keep], a_low[:keep], a_high[:keep]),
                         "b": (b.mean(-1)[:keep], b_low[:keep], b_high[:keep]), "apart": apart[:keep]}}


def claim_curve(ns: Sequence[int] = (3, 5, 10, 20), gaps: Sequence[float] = (0.0, 0.10), **kw: Any) -> dict[str, Any]:
    """:func:`claim_rates` for every number of seeds in ``ns`` and gap in ``gaps`` (the same ``seed`` each)."""
    rates = {g: [claim_rates(n, g, **kw) for n in ns] for g in gaps}
    return {"ns": list(ns), "gaps": list(gaps),
            "rates": {g: {rule: [r[rule] for r in rs] for rule in RULES} for g, rs in rates.items()}}


def seeds_needed(gap: float, base: float, spread: float, episodes: int, power: float = 0.8,
                 candidates: Sequence[int] = (3, 5, 10, 20, 50, 100), rule: str = "difference",
                 **kw: Any) -> int | None:
    """The smallest number of seeds in ``candidates`` at which a true ``gap`` is claimed (``rule``) in at least
    ``power`` of the simulated experiments; None if none of them reaches it."""
    if rule not in RULES:
        raise ValueError(f"rule={rule!r} is not allowed; use one of {RULES}.")
    _check_rate("power", power)
    for n in candidates:
        if claim_rates(n, gap, spread=spread, episodes=episodes, base=base, **kw)[rule] >= power:
            return int(n)
    return None


def ci_coverage(ns: Sequence[int] = (3, 5, 10, 20), mean: float = 0.74, spread: float = 0.10, episodes: int = 100,
                trials: int = 1000, n_resamples: int = 1000, confidence: float = 0.95, seed: int = 0) -> dict[str, Any]:
    """How often a nominal 95 % CI of one method's mean contains the true mean, over ``trials`` simulated sets of
    n seeds, for three intervals: the percentile bootstrap over seeds, Student's t over seeds, and the silent bug
    of resampling *episodes* pooled across seeds (every episode treated as independent)."""
    from scipy import stats

    check_int("trials", trials, 1)
    truth = true_mean(mean, spread)
    rng = np.random.default_rng(seed)
    out: dict[str, list[float]] = {"percentile bootstrap over seeds": [], "t interval over seeds": [],
                                   "bootstrap over pooled episodes (bug)": []}
    for n in ns:
        check_int("n_seeds", n, 2)
        x = simulate_scores(mean, spread, n_seeds=n, episodes=episodes, trials=trials, rng=rng)
        low, high = _batched_ci(x, confidence, n_resamples, rng)
        out["percentile bootstrap over seeds"].append(float(np.mean((low <= truth) & (truth <= high))))
        with warnings.catch_warnings():  # a set of identical scores has no t interval (NaN: not covered)
            warnings.simplefilter("ignore", RuntimeWarning)
            t = stats.ttest_1samp(x, truth, axis=-1).confidence_interval(confidence)
        out["t interval over seeds"].append(float(np.mean((t.low <= truth) & (truth <= t.high))))
        # resampling N pooled episodes with replacement draws Binomial(N, k / N) successes: exact quantiles
        total, pooled = n * episodes, x.mean(-1)
        tail = (1 - confidence) / 2
        plow = stats.binom.ppf(tail, total, pooled) / total
        phigh = stats.binom.ppf(1 - tail, total, pooled) / total
        out["bootstrap over pooled episodes (bug)"].append(float(np.mean((plow <= truth) & (truth <= phigh))))
    return {"ns": list(ns), "coverage": out, "truth": truth, "confidence": confidence, "trials": trials}


def pooled_episode_ci(scores: Sequence[float], episodes: int, confidence: float = 0.95, n_resamples: int = 10_000,
                      seed: int = 0) -> tuple[float, float]:
    """WRONG ON PURPOSE (the chapter's cautionary example): a CI that rebuilds every seed's episodes as 0/1
    outcomes, pools them and resamples *episodes*, as if all of them were independent draws of one policy."""
    from scipy import stats

    x = _scores(scores, "pooled_episode_ci")
    outcomes = np.concatenate([np.r_[np.ones(round(s * episodes)), np.zeros(episodes - round(s * episodes))]
                               for s in x])
    ci = stats.bootstrap((outcomes,), np.mean, confidence_level=confidence, n_resamples=n_resamples,
                         method="percentile", rng=np.random.default_rng(seed)).confidence_interval
    return float(ci.low), float(ci.high)


# -------------------------------------------------------------------------------------- exercise: the silent bug
def reported_success_row(curves_by_seed: Sequence[Sequence[float]], seed: int = 0) -> tuple[float, float, float]:
    """A results-table row, (mean, CI low, CI high) of the final success over seeds, from each seed's
    evaluations in training order. It runs, and it has a silent bug (the chapter's exercise 4)."""
    per_seed = [max(curve) for curve in curves_by_seed]
    low, high = bootstrap_ci(per_seed, seed=seed)
    return float(np.mean(per_seed)), low, high


def final_success_row(curves_by_seed: Sequence[Sequence[float]], seed: int = 0) -> tuple[float, float, float]:
    """The same row without the bug: the last evaluation of each seed, as ``results.final_success`` defines the
    final success (the reference of exercise 4)."""
    per_seed = [float(curve[-1]) for curve in curves_by_seed]
    low, high = bootstrap_ci(per_seed, seed=seed)
    return float(np.mean(per_seed)), low, high


def library_agreement(seed: int = 0) -> list[dict[str, Any]]:
    """The tables' own statistics (``analysis.statistics``: ``bootstrap_ci`` and ``iqm``) beside plain scipy calls
    on a few samples: the fidelity rerun's final tests of each method, and 4, 5, 8 and 20 simulated scores
    (seeded). ``bootstrap_ci`` is scipy's percentile bootstrap with a seeded generator, so its column checks that
    the wrapper (seeding, equal scores) changes nothing; the IQMs differ by definition where n is not a multiple
    of 4."""
    from scipy import stats

    from ddpgfd_core.analysis import statistics

    rng = np.random.default_rng(seed)
    fidelity = read_summary()
    samples = {f"{m}, {r.final_test.size} final tests": r.final_test for m, r in fidelity.runs.items()}
    for n in (4, 5, 8, 20):
        samples[f"{n} simulated scores"] = np.round(rng.normal(0.74, 0.1, n), 2)
    rows = []
    for name, x in samples.items():
        ci = stats.bootstrap((x,), np.mean, confidence_level=0.95, n_resamples=10_000, method="percentile",
                             rng=np.random.default_rng(seed)).confidence_interval
        rows.append({"sample": name, "results.bootstrap_ci": statistics.bootstrap_ci(x, seed=seed),
                     "scipy percentile": (float(ci.low), float(ci.high)), "results.iqm": statistics.iqm(x),
                     "scipy trim_mean(0.25)": float(stats.trim_mean(x, 0.25))})
    return rows


# ------------------------------------------------------------------------------------------------------- figures


# -------------------------------------------------------------------------------------------------------- widget


check_iqm = FunctionCheck(
    iqm_trimmed,
    lambda: [([0.71, 0.82, 0.72],), ([0.9, 0.1, 0.5, 0.3],), ([5.0, 1.0, 4.0, 2.0, 3.0],),
             ([0.2, 0.2, 0.2, 0.9, 0.0, 1.0, 0.4],), ([0.3],), (list(np.linspace(0, 1, 10) ** 2),),
             ([1.0, 0.0, 1.0, 0.0, 0.5, 0.5, 0.25, 0.75],)], "my_iqm",
    doc="Exercise 1: ``my_iqm(values)`` -> the interquartile mean, on hidden lists.",
    hint="Sort first; n // 4 scores go from each end (none when n < 4); average what is left.")
check_standard_error = AnswerCheck(
    lambda: 100 * binomial_se(0.72, 10), rtol=1e-2,
    doc="Exercise 2: the standard error in points of a 10-episode evaluation of a 72 % policy.",
    hint="sqrt(p (1 - p) / n) is a fraction; the answer is in points (x 100).",
    explain="a 10-episode average cannot tell 72 % from 86 % (the stacking rows of Table 1) by itself.")
check_seeds_needed = AnswerCheck(
    lambda spread: seeds_needed(gap=0.08, base=0.91, spread=spread, episodes=100, trials=400, seed=0),
    doc="Exercise 3: ``check_seeds_needed(answer, spread)``, seeds per method for an 8-point gap at 91 %.",
    hint="Call book.seeds_needed with the arguments given in the exercise; it returns the number.",
    explain="an 8-point gap at this spread needs tens of seeds per method, not three or five.")
check_row = FunctionCheck(
    final_success_row,
    lambda by_method: [(by_method["ours"],), (by_method["rainbow_ddpg"],),
                       ([[0.1, 0.9, 0.3], [0.2, 0.4, 0.6], [0.0, 0.8, 0.7]],), ([[0.5, 0.25], [0.75, 1.0]],)], "my_row",
    doc="Exercise 4: ``check_row(my_row, by_method)``: ``my_row(curves_by_seed)`` -> (mean, low, high) without the "
        "bug.",
    hint="Compare the function with the definition of 'final success' in the docstring of ddpgfd_core.analysis.results: "
         "which evaluation of each seed goes into a table?")

__all__ = ["check_iqm", "check_row", "check_seeds_needed", "check_standard_error", "CHECKPOINTS_DIR", "ci_coverage", "claim_curve", "claim_rates", "COMPARED", "exact_bootstrap", "exact_percentile_ci", "evaluation_swing", "final_success_row", "library_agreement", "mean_se", "MethodRuns", "paired_scores", "policy_rechecks", "pooled_episode_ci", "read_curves", "read_summary", "reported_success_row", "ResultSet", "RULES", "seed_spread", "seeds_needed", "simulate_scores", "true_mean"]
