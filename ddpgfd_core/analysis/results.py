"""Aggregation of training runs into the paper's results: final success per seed, bootstrap confidence intervals,
interquartile means, learning curves (the paper's Fig. 3) and Tables 1 and 2 beside the paper's numbers.

A *run* is a folder written by ``ddpgfd_core.run.train`` and read through ``ddpgfd_core.run.runs``; ``find_runs(root)``
collects every run below ``root`` from its ``config.json``, so the folder names do not matter here. Runs are
grouped by (task, method, obs, action_dims); the seeds of a group are its independent samples.

Definitions (all success rates are fractions in [0, 1] of deterministic-policy evaluation episodes):

- *final success* of a run: the mean ``success_rate`` of its last ``last_k`` evaluation lines (``"kind": "eval"``;
  the ``"pretrain"`` line is not one), ``last_k = 1`` by default, i.e. the last evaluation.
- *finished*: the last evaluation's ``env_steps`` reached the run's configured ``steps`` (or the run stopped at its
  wall-clock budget). Unfinished runs with at least one evaluation are included in the statistics and flagged;
  runs without an evaluation are left out.
- *final test* of a finished run: its last checkpoint on ``FINAL_TEST_EPISODES`` (100) fresh episodes, evaluation
  seed ``FINAL_TEST_SEED_OFFSET + seed`` (disjoint from the periodic evaluations), cached in the run's
  ``final_test.json`` (``evaluation.final_test``). At a success rate of 70 % a 20-episode evaluation has a binomial standard
  error of about 10 points, the final test about 4.6: it is the better estimate of the final policy; the tables
  show both.
- *mean* and *95 % CI*: the mean of the final successes across seeds and its percentile bootstrap interval
  (``bootstrap_ci``); *IQM*: the interquartile mean across seeds (``iqm``); both from ``analysis.statistics``.

``aggregate(root, results_dir)`` writes, into ``results_dir``:

- ``summary.json``: provenance (command, commit, machine, time), ``entries`` (one per group) and ``markdown``
  (both tables, so ``benchmarks/readme_tables.py`` can copy them into a ``<!-- results:summary -->`` block);
- ``curves_<task>.png``: success rate against env steps, one line per group of the task (mean across seeds) with
  a shaded pointwise 95 % bootstrap band;
- ``table1.md`` / ``table1.csv``: pick-and-place and stack x method (5-D actions), ours beside the paper's Table 1;
- ``table2.md`` / ``table2.csv``: irregular objects, method ``ours``, 4-D vs 5-D actions, beside the paper's Table 2;
- where ablations or demo counts were run, ``table_ablations.*``, ``ablations.png``, ``demo_count.*`` and
  ``demo_count.png`` (``ddpgfd_core.analysis.ablations``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ddpgfd_core.run.runs import (CONFIG_NAME, FINAL_TEST_EPISODES, FINAL_TEST_NAME, FINAL_TEST_SEED_OFFSET, METRICS_NAME, budget_stop, config_sha256, edited_config,
                              eval_lines, git_commit, metrics_lines, reached_budget, read_config,
                              read_metrics)
from ddpgfd_core.run.record import provenance_record, write_json
from ddpgfd_core.analysis.ablations import write_variant_results
from ddpgfd_core.analysis.statistics import bootstrap_band, bootstrap_ci, check_bootstrap, iqm
from ddpgfd_core.analysis.tables import caption, markdown_table, table_rows, write_csv
from ddpgfd_core.analysis.wallclock import write_time_to

PAPER_TABLE1: dict[tuple[str, str], float] = {
    ("pick_and_place", "ours"): 95.0, ("pick_and_place", "rainbow_ddpg"): 87.0,
    ("pick_and_place", "aac"): 50.0, ("pick_and_place", "her"): 0.0,
    ("stack", "ours"): 86.0, ("stack", "rainbow_ddpg"): 72.0, ("stack", "aac"): 38.0, ("stack", "her"): 0.0,
}
"""The paper's Table 1: final success rate in percent, (task, method) -> %."""
PAPER_TABLE2: dict[int, float] = {4: 54.0, 5: 72.0}
"""The paper's Table 2: success rate in percent of ``ours`` on irregular objects, action dims -> %."""
TABLE1_TASKS = ("pick_and_place", "stack")
TABLE1_METHODS = ("ours", "rainbow_ddpg", "aac", "her", "ddpg")
"""Rows of Table 1; ``ddpg`` is not in the paper (its paper column shows "-")."""
TABLE2_TASK = "irregular"
TABLE2_TASKS = ("irregular", "elongated")
"""Rows of Table 2: the paper's irregular objects, and the controlled elongated set (no paper number) on which a
fixed yaw measurably fails (``envs/tasks/elongated.py``)."""
TABLE2_METHOD = "ours"
CURVE_FIELDS = ("task", "method", "obs", "action_dims", "seed", "env_steps", "wall_s", "success_rate",
                "eval_episodes", "train_success_rate", "demo_fraction", "is_ess", "q_filter_pass", "actor_bc",
                "q_mean", "critic_loss", "buffer_demo_start", "buffer_span", "det_err_object", "det_err_gripper",
                "det_err_target")
"""Columns of ``curves.csv``: one row per evaluation of every run (what the curve PNGs draw, and more)."""
TABLE2_ACTION_DIMS = (4, 5)

GroupKey = tuple[str, str, str, int]
"""(task, method, obs, action_dims)."""


def final_success(evals: Sequence[dict[str, Any]], last_k: int = 1) -> float:
    """Mean ``success_rate`` of the last ``last_k`` evaluation lines (``last_k`` >= 1; fewer lines: all of them)."""
    if isinstance(last_k, bool) or not isinstance(last_k, int) or last_k < 1:
        raise ValueError(f"last_k={last_k!r} is not allowed; use an integer >= 1.")
    if not evals:
        raise ValueError("final_success needs at least one evaluation line.")
    return float(np.mean([float(e["success_rate"]) for e in evals[-last_k:]]))


# ------------------------------------------------------------------------------------------------------------------
# Runs on disk
# ------------------------------------------------------------------------------------------------------------------
@dataclass
class RunRecord:
    """One run folder: what ``config.json`` says it is, and its evaluation lines."""

    folder: Path
    task: str
    method: str
    obs: str
    action_dims: int
    seed: int
    target_steps: int
    """The run's configured length in env steps (``config.train.steps``)."""
    evals: list[dict[str, Any]] = field(default_factory=list)
    budget_s: float | None = None
    """The wall-clock budget the run stopped at, when its metrics end with a ``budget_stop`` line (else None)."""
    final_test: float | None = None
    """Success rate of the final test (``final_test``), once ``aggregate`` has run or loaded it; else None."""

    @property
    def key(self) -> GroupKey:
        return (self.task, self.method, self.obs, self.action_dims)

    @property
    def env_steps(self) -> int:
        """Env steps of the last evaluation (0 before the first)."""
        return int(self.evals[-1]["env_steps"]) if self.evals else 0

    @property
    def finished(self) -> bool:
        """Reached its configured env steps, or the wall-clock budget it was trained under."""
        return bool(self.evals) and (self.env_steps >= self.target_steps or self.budget_s is not None)


def load_run(folder: str | os.PathLike[str]) -> RunRecord | None:
    """The run in ``folder``, or None when it has no readable ``config.json``, or one changed since the run started
    (a warning says so)."""
    folder = Path(folder)
    try:
        cfg = read_config(folder)
        if edited_config(folder, cfg):
            warnings.warn(f"{str(folder / CONFIG_NAME)!r} was changed after its run started (its sha256 is not the "
                          f"one in provenance.json), so the run is left out; restore the file to count it.",
                          stacklevel=2)
            return None
        method = "+".join([cfg["method"], *cfg.get("ablations", [])])  # the variant label, e.g. ours+no_bc
        rows = read_metrics(folder / METRICS_NAME)
        return RunRecord(folder=folder, task=cfg["env"]["task"], method=method, obs=cfg["env"]["obs"],
                         action_dims=int(cfg["env"]["action_dims"]), seed=int(cfg["train"]["seed"]),
                         target_steps=int(cfg["train"]["steps"]), evals=eval_lines(rows), budget_s=budget_stop(rows))
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError):
        return None


def find_runs(root: str | os.PathLike[str]) -> list[RunRecord]:
    """Every run folder (one holding ``config.json``) at any depth below ``root``, sorted by group and seed."""
    root = Path(root)
    runs = [r for r in (load_run(p.parent) for p in sorted(root.rglob(CONFIG_NAME))) if r is not None] \
        if root.is_dir() else []
    return sorted(runs, key=lambda r: (r.key, r.seed, str(r.folder)))


def group_runs(runs: Iterable[RunRecord]) -> dict[GroupKey, list[RunRecord]]:
    """Runs with at least one evaluation, grouped by (task, method, obs, action_dims), sorted by seed."""
    groups: dict[GroupKey, list[RunRecord]] = {}
    for r in sorted(runs, key=lambda r: (r.key, r.seed)):
        if r.evals:
            groups.setdefault(r.key, []).append(r)
    return groups


def summarize(runs: Iterable[RunRecord], last_k: int = 1, *, confidence: float = 0.95, n_boot: int = 10_000,
              seed: int = 0) -> list[dict[str, Any]]:
    """One entry per group (see ``group_runs``): per-seed lists (``seeds``, ``folders``, ``env_steps`` of the last
    evaluation, ``target_steps``, ``finished``, ``final_success``, ``final_test``), and across seeds ``n_seeds``,
    ``n_finished``, ``mean``, ``ci_low``, ``ci_high`` (``bootstrap_ci`` at ``confidence``) and ``iqm``, and over the
    seeds with a final test ``n_tested``, ``test_mean``, ``test_ci_low``, ``test_ci_high`` (None when none has
    one), success as fractions."""
    entries = []
    for (task, method, obs, dims), group in group_runs(runs).items():
        finals = [final_success(r.evals, last_k) for r in group]
        low, high = bootstrap_ci(finals, confidence, n_boot, seed)
        tests = [r.final_test for r in group if r.final_test is not None]
        t_low, t_high = bootstrap_ci(tests, confidence, n_boot, seed) if tests else (None, None)
        entries.append({
            "task": task, "method": method, "obs": obs, "action_dims": dims,
            "seeds": [r.seed for r in group], "folders": [r.folder.name for r in group],
            "env_steps": [r.env_steps for r in group], "target_steps": [r.target_steps for r in group],
            "finished": [r.finished for r in group], "final_success": finals,
            "budget_hours": [None if r.budget_s is None else r.budget_s / 3600 for r in group],
            "n_seeds": len(group), "n_finished": sum(r.finished for r in group),
            "mean": float(np.mean(finals)), "ci_low": low, "ci_high": high, "iqm": iqm(finals),
            "final_test": [r.final_test for r in group], "n_tested": len(tests),
            "test_mean": float(np.mean(tests)) if tests else None, "test_ci_low": t_low, "test_ci_high": t_high,
            "last_k": last_k, "confidence": confidence,
        })
    return entries


# ------------------------------------------------------------------------------------------------------------------
# Learning curves (Fig. 3)
# ------------------------------------------------------------------------------------------------------------------
def learning_curve(group: Sequence[RunRecord], confidence: float = 0.95, n_boot: int = 2000,
                   seed: int = 0) -> dict[str, np.ndarray]:
    """Mean success across the seeds of ``group`` at every env step where all of them were evaluated, with a
    pointwise percentile bootstrap band: arrays ``env_steps``, ``mean``, ``low``, ``high`` (empty when the seeds
    share no evaluation step)."""
    if not group:
        raise ValueError("learning_curve needs at least one run.")
    per_run = [{int(e["env_steps"]): float(e["success_rate"]) for e in r.evals} for r in group]
    common = sorted(set.intersection(*(set(d) for d in per_run)))
    if not common:
        empty = np.zeros(0)
        return {"env_steps": empty.astype(int), "mean": empty, "low": empty, "high": empty}
    values = np.array([[d[s] for s in common] for d in per_run])  # (seeds, steps)
    low, high = bootstrap_band(values, confidence, n_boot, seed)
    return {"env_steps": np.array(common), "mean": values.mean(axis=0), "low": low, "high": high}


_METHOD_COLOURS = {"ours": "tab:red", "rainbow_ddpg": "tab:blue", "aac": "tab:green", "her": "tab:purple",
                   "ddpg": "tab:gray"}
_METHOD_MARKERS = {"ours": "o", "rainbow_ddpg": "s", "aac": "^", "her": "D", "ddpg": "v"}


def plot_curves(runs: Iterable[RunRecord], out_dir: str | os.PathLike[str], *, confidence: float = 0.95,
                n_boot: int = 2000, seed: int = 0) -> list[Path]:
    """Write ``curves_<task>.png`` per task (the paper's Fig. 3): success rate against env steps, one line per
    (method, obs, action_dims) group, the mean across seeds with its pointwise bootstrap band shaded. Where a task
    has both plain methods and variants (labels with switches, ``ours+no_bc``), the plain methods keep
    ``curves_<task>.png`` and the variants go to ``curves_<task>_variants.png``, each drawn beside the method it
    varies, so that neither figure has more lines than it can label. Returns the paths written."""
    groups = group_runs(runs)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    order = {m: i for i, m in enumerate(_METHOD_COLOURS)}
    for task in sorted({k[0] for k in groups}):
        keys = sorted((k for k in groups if k[0] == task), key=lambda k: (order.get(k[1], len(order)), k))
        plain = [k for k in keys if "+" not in k[1]]
        variants = [k for k in keys if "+" in k[1]]
        if plain and variants:
            bases = {k[1].split("+")[0] for k in variants}
            figures = [(f"curves_{task}.png", plain, task),
                       (f"curves_{task}_variants.png", [k for k in plain if k[1] in bases] + variants,
                        f"{task}, variants")]
        else:
            figures = [(f"curves_{task}.png", keys, task)]
        for name, drawn, title in figures:
            written.append(_curve_figure(groups, drawn, out_dir / name, title, confidence, n_boot, seed))
    return written


def _curve_figure(groups: dict[GroupKey, list[RunRecord]], keys: Sequence[GroupKey], path: Path, title: str,
                  confidence: float, n_boot: int, seed: int) -> Path:
    """One figure of ``plot_curves``: a line (and band) per group of ``keys``; the plain methods in their own
    colours, variants in tab20's, the legend beside the axes once there are more than eight lines."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure  # no pyplot: no global backend is touched (the canvas is Agg)

    several_obs = len({k[2] for k in keys}) > 1
    several_dims = len({k[3] for k in keys}) > 1
    crowded = len(keys) > 8
    fig = Figure(figsize=(9.6 if crowded else 6.4, 4.6 if crowded else 4.0))
    ax = fig.subplots()
    tab20 = colormaps["tab20"]
    palette = [tab20(j) for j in range(20) if j not in (0, 1, 6, 7)]  # not ours's red or rainbow_ddpg's blue
    n_variants = 0
    for i, key in enumerate(keys):
        _, method, obs, dims = key
        curve = learning_curve(groups[key], confidence, n_boot, seed)
        if curve["env_steps"].size == 0:
            continue
        label = method + "".join([f", {obs}" if several_obs else "", f", {dims}-D" if several_dims else ""])
        label += f" ({len(groups[key])} seed{'s' if len(groups[key]) != 1 else ''})"
        if "+" in method:
            colour = palette[n_variants % len(palette)]
            n_variants += 1
        else:
            colour = _METHOD_COLOURS.get(method, f"C{i}")
        style = "--" if (several_obs and obs == "pixels") or (several_dims and dims == 4) else "-"
        # Curves that coincide (several methods at 0 %) stay visible: each has its method's hollow marker,
        # the earlier-drawn ones larger, so coincident points show as nested shapes.
        few_points = curve["env_steps"].size < 30
        ax.plot(curve["env_steps"], curve["mean"], style, color=colour, label=label,
                marker=_METHOD_MARKERS.get(method, ".") if few_points else None,
                markersize=3.0 + 1.0 * (len(keys) - 1 - i), markerfacecolor="none",
                linewidth=2.0 if crowded and "+" not in method else 1.2)
        ax.fill_between(curve["env_steps"], curve["low"], curve["high"], color=colour,
                        alpha=0.08 if crowded else 0.2, linewidth=0)
    ax.set_xlabel("env steps")
    ax.set_ylabel("success rate (deterministic policy)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if crowded:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    else:
        ax.legend(loc="best", fontsize="small")
    ax.set_title(f"{title}: mean over seeds, shaded {100 * confidence:.0f} % bootstrap CI")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


DETECTION_NAMES = ("object", "gripper", "target")


def plot_detection_curves(runs: Iterable[RunRecord], out_dir: str | os.PathLike[str]) -> list[Path]:
    """``detection_<task>.png`` per task with pixel runs that log detection errors (the paper's Fig. 4b): the
    mean error of the predicted object, gripper and goal positions (cm; a training-batch mean over each
    evaluation interval) against env steps, one panel per position, one line per run."""
    from matplotlib.figure import Figure

    runs = [r for r in runs if r.obs == "pixels" and any("det_err_object" in e for e in r.evals)]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for task in sorted({r.task for r in runs}):
        fig = Figure(figsize=(9.6, 3.4))
        axes = fig.subplots(1, 3, sharey=True)
        for r in sorted((r for r in runs if r.task == task), key=lambda r: (r.method, r.seed)):
            rows = [e for e in r.evals if "det_err_object" in e]
            steps = [e["env_steps"] for e in rows]
            for ax, name in zip(axes, DETECTION_NAMES):
                ax.plot(steps, [100 * e[f"det_err_{name}"] for e in rows], label=f"{r.method} s{r.seed}",
                        color=_METHOD_COLOURS.get(r.method.split("+")[0]), alpha=0.5 + 0.5 / (1 + r.seed))
        for ax, name in zip(axes, DETECTION_NAMES):
            ax.set_title(f"{'goal' if name == 'target' else name} position")
            ax.set_xlabel("env steps")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("mean detection error (cm)")
        axes[0].legend(fontsize="small")
        fig.suptitle(f"{task}: the pixel actor's detection head during training")
        fig.tight_layout()
        path = out_dir / f"detection_{task}.png"
        fig.savefig(path, dpi=110)
        written.append(path)
    return written


# ------------------------------------------------------------------------------------------------------------------
# Tables 1 and 2
# ------------------------------------------------------------------------------------------------------------------
def table1(entries: Sequence[dict[str, Any]], action_dims: int = 5,
           last_k: int = 1) -> tuple[str, list[dict[str, Any]]]:
    """The paper's Table 1 (pick-and-place and stack x method, ``action_dims``-D actions) from ``summarize``'s
    entries: (Markdown, CSV rows with ``TABLE_FIELDS``), one row per method and obs mode run."""
    cells = [(t, m, action_dims, PAPER_TABLE1.get((t, m))) for t in TABLE1_TASKS for m in TABLE1_METHODS]
    rows = table_rows("1", cells, entries)
    return markdown_table(rows, caption(1, f"Pick-and-place and stacking, {action_dims}-D actions, against the "
                                       f"paper's Table 1.", last_k)), rows


def table2(entries: Sequence[dict[str, Any]], last_k: int = 1) -> tuple[str, list[dict[str, Any]]]:
    """The paper's Table 2 (irregular objects, method ``ours``, 4-D vs 5-D actions) from ``summarize``'s entries:
    (Markdown, CSV rows with ``TABLE_FIELDS``). Below the preset's rows of a task come those of every variant of it
    run there (a label with switches, ``ours+demos_100``), both action spaces, so a missing one shows as not run."""
    from ddpgfd_core.presets import split_label

    cells = []
    for task in TABLE2_TASKS:
        variants = sorted({e["method"] for e in entries if e["task"] == task
                           and split_label(e["method"])[0] == TABLE2_METHOD and e["method"] != TABLE2_METHOD})
        cells += [(task, label, d, PAPER_TABLE2[d] if task == TABLE2_TASK and label == TABLE2_METHOD else None)
                  for label in [TABLE2_METHOD, *variants] for d in TABLE2_ACTION_DIMS]
    rows = table_rows("2", cells, entries)
    return markdown_table(rows, caption(2, "Irregular objects (pybullet's random_urdfs) and the controlled elongated "
                                       "set, 4-D (x, y, z, gripper) against 5-D (+ rotation) actions, against the "
                                       "paper's Table 2 (its objects only); variants (ours+<switches>, "
                                       "presets.ABLATIONS) below the preset.", last_k)), rows


def write_curves_csv(runs: Iterable[RunRecord], path: str | os.PathLike[str]) -> Path:
    """Every evaluation of every run as one CSV row (``CURVE_FIELDS``; empty where a run did not log a field)."""
    path = Path(path)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CURVE_FIELDS)
        writer.writeheader()
        for r in sorted(runs, key=lambda r: (r.task, r.method, r.obs, r.action_dims, r.seed)):
            for e in r.evals:
                row = {"task": r.task, "method": r.method, "obs": r.obs, "action_dims": r.action_dims,
                       "seed": r.seed}
                row.update({k: e.get(k, "") for k in CURVE_FIELDS[5:]})
                writer.writerow(row)
    return path


# ------------------------------------------------------------------------------------------------------------------
# Everything
# ------------------------------------------------------------------------------------------------------------------
def aggregate(root: str | os.PathLike[str], results_dir: str | os.PathLike[str] = "data/results", last_k: int = 1,
              confidence: float = 0.95, n_boot: int = 10_000, seed: int = 0, command: str = "",
              commit: str | None = None, final_episodes: int = FINAL_TEST_EPISODES) -> dict[str, Any]:
    """Summarise every run below ``root`` and write ``summary.json``, the curves and Tables 1 and 2 into
    ``results_dir`` (see the module docstring). Every finished run gets its final test on ``final_episodes``
    episodes (cached; 0: none). Returns the summary record (as written to ``summary.json``) with ``files``, the
    paths written. ``commit`` defaults to ``ddpgfd_core.run.runs.git_commit()``."""
    if commit is None:
        commit = git_commit()
    check_bootstrap(confidence, n_boot)
    if isinstance(final_episodes, bool) or not isinstance(final_episodes, int) or final_episodes < 0:
        raise ValueError(f"final_episodes={final_episodes!r} is not allowed; use an integer >= 0 (0: no final test).")
    from ddpgfd_core.run.evaluation import final_test  # here: the tables need no torch or simulator

    runs = find_runs(root)
    for r in runs:
        if final_episodes and r.finished:
            test = final_test(r.folder, r.seed, final_episodes)
            r.final_test = None if test is None else float(test["success_rate"])
    entries = summarize(runs, last_k, confidence=confidence, n_boot=n_boot, seed=seed)
    out = Path(results_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "summary.json"]
    files += plot_curves(runs, out, confidence=confidence, n_boot=min(n_boot, 2000), seed=seed)
    files += plot_detection_curves(runs, out)
    tables = []
    files.append(write_curves_csv(runs, out / "curves.csv"))
    for name, (markdown, rows) in [("table1", table1(entries, last_k=last_k)), ("table2", table2(entries, last_k))]:
        (out / f"{name}.md").write_text(markdown)
        write_csv(out / f"{name}.csv", rows)
        files += [out / f"{name}.md", out / f"{name}.csv"]
        tables.append(markdown)

    variant_files, variant_tables = write_variant_results(entries, out, last_k=last_k)
    files += variant_files
    tables += variant_tables

    time_files, time_tables = write_time_to(runs, out)
    files += time_files
    tables += time_tables
    record = provenance_record(
        command, commit, root=str(root), seeds=sorted({s for e in entries for s in e["seeds"]}), last_k=last_k,
        confidence=confidence, n_boot=n_boot, bootstrap_seed=seed, final_test_episodes=final_episodes,
        final_test_seed_offset=FINAL_TEST_SEED_OFFSET, runs_found=len(runs),
        runs_without_evaluation=[str(r.folder) for r in runs if not r.evals], files=[str(p) for p in files],
        markdown="\n".join(tables), entries=entries)
    write_json(out / "summary.json", _json_safe(record))
    return record


def __getattr__(name: str) -> Any:
    """``results.final_test``: the final test lives beside ``evaluate`` in ``ddpgfd_core.run.evaluation``; it is
    imported on first use so that this module stays free of torch and the simulator."""
    if name == "final_test":
        from ddpgfd_core.run.evaluation import final_test

        return final_test
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _json_safe(x: Any) -> Any:
    """NaN/inf become None (JSON has no NaN); tuples become lists."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


__all__ = ["FINAL_TEST_EPISODES", "FINAL_TEST_NAME", "FINAL_TEST_SEED_OFFSET", "PAPER_TABLE1", "PAPER_TABLE2", "RunRecord", "aggregate", "bootstrap_ci",
           "eval_lines", "final_success", "final_test", "find_runs", "group_runs", "iqm", "learning_curve", "load_run",
           "config_sha256", "metrics_lines", "plot_curves", "reached_budget", "read_metrics", "summarize", "table1", "table2"]
