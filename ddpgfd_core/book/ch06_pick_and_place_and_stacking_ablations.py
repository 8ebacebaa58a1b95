"""Chapter 06's readers of the ablations and the demo count: the variant tables the sweep's aggregation wrote, each
switch's effect on its seed against ``ours`` with an episode interval, and the critic's gap between the demo's
action and the actor's over the ablation runs. Everything here reads ``data/``; nothing trains."""

from __future__ import annotations

import csv
import json
import os
from typing import Any, Mapping, Sequence

import numpy as np

from ddpgfd_core.book.runtime import FIDELITY_DIR, ROOT
from ddpgfd_core.analysis.statistics import binomial_se, compare_methods, mcnemar_exact_p, normal_ci, paired_table
from ddpgfd_core.run.runs import read_final_test

VARIANT_RESULTS = {
    "ablations": ("table_ablations.md", "table_ablations.csv", "ablations.png", "ablations"),
    "candidates": ("table_candidates.md", "table_candidates.csv", None, "candidates"),
    "demo_count": ("demo_count.md", "demo_count.csv", "demo_count.png", "demos"),
}
"""name -> (Markdown, CSV, figure or None, in ``data/results/fidelity``; stage of ``benchmarks/fidelity_runs.sh``)."""


def variant_results(directory: str | None = None) -> dict[str, dict[str, Any]]:
    """The ablation table and the demo-count sensitivity as the sweep's aggregation wrote them
    (``ddpgfd_core.analysis.ablations``): per name of ``VARIANT_RESULTS`` a dict with ``markdown``, ``rows`` (the CSV) and
    ``png`` (a path), each None where those runs have not been made, and ``command``, the one that makes them."""
    directory = directory or FIDELITY_DIR
    found = {}
    for name, (md, table, png, stage) in VARIANT_RESULTS.items():
        paths = [os.path.join(directory, f) for f in (md, table, png) if f is not None]
        entry: dict[str, Any] = {"markdown": None, "rows": None, "png": None,
                                 "command": f"bash benchmarks/fidelity_runs.sh {stage} aggregate"}
        if all(os.path.isfile(p) for p in paths):
            with open(paths[0]) as f:
                entry["markdown"] = f.read()
            with open(paths[1], newline="") as f:
                entry["rows"] = list(csv.DictReader(f))
            entry["png"] = paths[2] if png is not None else None
        found[name] = entry
    return found


FIDELITY_ARCHIVE_DIR = os.path.join(ROOT, "data", "runs", "fidelity")
"""The archived runs the fidelity tables are aggregated from (each run's ``final_test.json`` gives its episodes)."""


def _test_record(folder: str, archive: str) -> dict[str, Any] | None:
    """The archived ``final_test.json`` of one run, None where it is absent."""
    return read_final_test(os.path.join(archive, folder))


def _episode_variance(a_rate: float, a: dict[str, Any], b_rate: float,
                      b: dict[str, Any]) -> tuple[float, dict[str, Any] | None]:
    """Variance of the difference of two final tests' success rates from their episodes alone, and, where both
    kept their outcomes on the same seeds, the paired counts with McNemar's p (paired: the variance of the mean of
    per-episode differences; else two independent binomials)."""

    if "successes" in a and "successes" in b and a["seeds"] == b["seeds"] and len(a["successes"]) == len(b["successes"]):
        t = paired_table(a["successes"], b["successes"])
        n = len(a["successes"])
        var = ((t["only A"] + t["only B"]) / n - ((t["only A"] - t["only B"]) / n) ** 2) / n
        return var, {"only_ablation": t["only A"], "only_ours": t["only B"], "episodes": n,
                     "p": mcnemar_exact_p(a["successes"], b["successes"])}
    return binomial_se(a_rate, int(a["episodes"])) ** 2 + binomial_se(b_rate, int(b["episodes"])) ** 2, None


def ablation_effects(summary: str | None = None, archive: str | None = None, action_dims: int = 5,
                     seed: int = 0) -> list[dict[str, Any]]:
    """Each ablation (``ablations.is_ablation``) of the fidelity ``summary.json`` on ``ablations.ABLATION_TASK``
    against ``ours`` there, from the seeds' final tests (fractions):

    - ``switch`` (the label after ``ours+``), ``same_as`` (the method whose runs it reads where its configuration
      is that method's, ``ablations.SAME_CONFIG_AS``; else None), ``seeds``, ``final_test`` (per seed), ``mean``;
    - ``diff``: its mean minus ``ours``'s (negative: switching the part off lost success);
    - ``shared``: the seeds both ran, ``shared_diff``: the mean over those seeds of (ablation - ours) on the same
      seed, and ``episode_ci``: a 95 % normal interval of that difference from the episodes alone (each seed's
      100 test episodes as binomial draws, or, where both runs kept their outcomes, as paired differences on the
      same scenes; it leaves out the spread between seeds, so it is narrower than the truth);
    - ``paired``: for each shared seed where both final tests kept their per-episode outcomes, the episodes only
      the ablation solved (``only_ablation``), only ``ours`` solved (``only_ours``) and McNemar's exact ``p``;
    - ``below_all``: every seed of the ablation scored below every seed of ``ours``;
    - ``compare``: ``compare_methods(ablation, ours)`` (bootstrap CI of the difference over seeds, Welch) once both
      have >= 2 seeds, else None.

    Sorted by ``diff``, the largest loss first; empty until an ablation has a final test."""
    from ddpgfd_core.analysis.ablations import ABLATION_BASE, ABLATION_TASK, is_ablation, with_same_config_runs

    archive = archive or FIDELITY_ARCHIVE_DIR
    with open(summary or os.path.join(FIDELITY_DIR, "summary.json")) as f:
        entries = [e for e in with_same_config_runs(json.load(f)["entries"])
                   if e["task"] == ABLATION_TASK and e["action_dims"] == action_dims and e["obs"] == "state"]

    def tested(e: dict[str, Any]) -> dict[int, tuple[float, dict[str, Any] | None]]:
        return {s: (t, _test_record(folder, archive)) for s, t, folder in zip(e["seeds"], e["final_test"], e["folders"])
                if t is not None}

    base = next((tested(e) for e in entries if e["method"] == ABLATION_BASE), {})
    if not base:
        return []
    effects = []
    for e in entries:
        if not is_ablation(e["method"]) or not tested(e):
            continue
        runs = tested(e)
        finals = [runs[s][0] for s in sorted(runs)]
        shared = sorted(set(runs) & set(base))
        row: dict[str, Any] = {"switch": e["method"][len(ABLATION_BASE) + 1:], "same_as": e.get("same_as"),
                               "seeds": sorted(runs),
                               "final_test": finals, "mean": float(np.mean(finals)),
                               "diff": float(np.mean(finals) - np.mean([t for t, _ in base.values()])),
                               "shared": shared, "shared_diff": None, "episode_ci": None, "paired": {},
                               "below_all": max(finals) < min(t for t, _ in base.values()), "compare": None}
        if shared:
            diffs = [runs[s][0] - base[s][0] for s in shared]
            row["shared_diff"] = float(np.mean(diffs))
            if all(runs[s][1] and base[s][1] for s in shared):  # variance of a mean of per-seed differences
                parts = {s: _episode_variance(*runs[s], *base[s]) for s in shared}
                se = float(np.sqrt(sum(v for v, _ in parts.values()) / len(shared) ** 2))
                row["episode_ci"] = normal_ci(row["shared_diff"], se)
                row["paired"] = {s: pair for s, (_, pair) in parts.items() if pair is not None}
        if len(finals) >= 2 and len(base) >= 2:
            row["compare"] = compare_methods(finals, [t for t, _ in base.values()], seed=seed)
        effects.append(row)
    return sorted(effects, key=lambda r: r["diff"])


def ablation_lines(effects: Sequence[dict[str, Any]]) -> list[str]:
    """One sentence per row of ``ablation_effects``, in points, saying how many seeds it rests on."""
    lines = []
    for r in effects:
        seeds = ", ".join(f"{100 * t:.0f}" for t in r["final_test"])
        twin = f" (= {r['same_as']}'s runs)" if r.get("same_as") else ""
        text = (f"{r['switch']}{twin}: {100 * r['mean']:.0f} % ({len(r['seeds'])} seed(s): {seeds}), "
                f"{100 * r['diff']:+.0f} points")
        if r["episode_ci"] is not None:
            low, high = r["episode_ci"]
            text += (f"; on the same seed(s) {100 * r['shared_diff']:+.0f} [{100 * low:+.0f}, {100 * high:+.0f}] from "
                     f"the test episodes alone")
        for s, pair in sorted(r.get("paired", {}).items()):
            text += (f"; seed {s}, episode by episode: {pair['only_ablation']} solved only with it off, "
                     f"{pair['only_ours']} only by ours, McNemar p = {pair['p']:.2g}")
        if r["compare"] is not None:
            low, high = r["compare"]["difference_ci"]
            text += f"; over seeds [{100 * low:+.0f}, {100 * high:+.0f}]"
        text += "; every seed below every seed of ours" if r["below_all"] else ""
        lines.append(text)
    return lines


DEMO_GAP_FIELDS = ("env_steps", "success_rate", "q_demo", "q_pi_demo", "q_filter_pass")
"""What ``demo_action_gap`` reads from each evaluation line of a run's ``metrics.jsonl``."""


def demo_action_gap(labels: Sequence[str] = ("ours", "ours+no_bc"), seed: int = 0, task: str = "pick_and_place",
                    archive: str | None = None) -> dict[str, dict[str, np.ndarray]]:
    """Per method label, the archived run of ``seed`` on ``task`` (5-D, state): ``DEMO_GAP_FIELDS`` over its
    evaluations, from the actor update just before each (``agent._actor_step``): ``q_demo`` is critic 1's mean
    Q(s, a_D) on the batch's demo rows, ``q_pi_demo`` its mean Q(s, pi(s)) on the same rows, ``q_filter_pass`` the
    share of those rows where the demo's action scores higher (logged whether or not the Q-filter is on), and
    ``gap`` = ``q_demo - q_pi_demo``. Labels without such a run are left out."""
    from ddpgfd_core.run.runs import read_evals

    archive = archive or FIDELITY_ARCHIVE_DIR
    out = {}
    for label in labels:
        folder = os.path.join(archive, f"{task}_{label}_state_5d_s{seed}")
        evals = [e for e in read_evals(folder) if all(e.get(k) is not None for k in DEMO_GAP_FIELDS)]
        if evals:
            found = {k: np.array([float(e[k]) for e in evals]) for k in DEMO_GAP_FIELDS}
            found["gap"] = found["q_demo"] - found["q_pi_demo"]
            out[label] = found
    return out


def plot_demo_action_gap(gaps: Mapping[str, Mapping[str, np.ndarray]]):
    """Three panels against env steps, one line per label of ``demo_action_gap``: success (20-episode
    evaluations), Q(s, a_D) - Q(s, pi(s)) on demo states, and the share of demo rows where the demo's action scores
    higher."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11.5, 3.4), dpi=100)
    panels = (("success_rate", "success rate (evaluations)"), ("gap", "Q(s, a_demo) - Q(s, pi(s)), demo rows"),
              ("q_filter_pass", "share of demo rows: a_demo scores higher"))
    for ax, (key, title) in zip(axes, panels):
        for label, g in gaps.items():
            ax.plot(g["env_steps"], g[key], marker=".", label=label)
        if key == "gap":
            ax.axhline(0.0, color="0.5", linewidth=0.8)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(lambda x, _: f"{x / 1000:.0f}k")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


__all__ = ["ablation_effects", "ablation_lines", "demo_action_gap", "DEMO_GAP_FIELDS", "FIDELITY_ARCHIVE_DIR", "plot_demo_action_gap", "variant_results", "VARIANT_RESULTS"]
