"""Which part of the agent carries how much: the ablation table and figure, and the demo-count sensitivity.

Both read the per-group entries of ``results.summarize`` (one group per task, method label, obs, action dims), where
a method label names a preset and its switches (``presets.ABLATIONS``): ``ours+no_bc`` is ``ours`` with behaviour
cloning off. ``results.aggregate`` calls ``write_variant_results`` whenever such variants were run, so the same
command that writes Tables 1 and 2 writes these:

- ``table_ablations.md`` / ``.csv`` and ``ablations.png``: ``ours`` and every ``ours+<switch>`` variant on
  ``ABLATION_TASK`` (each of the paper's ingredients, and each fidelity fix, switched off in turn; the paper shows
  no ablation). The figure draws each variant's final test (100 new episodes per seed; the last 20-episode
  evaluation where no seed has finished) with its 95 % bootstrap CI over seeds, beside ``ours``'s.
- ``table_candidates.md`` / ``.csv``: ``ours`` with each candidate against the policy's swing between
  evaluations added (``CANDIDATE_SWITCHES``: a slowly averaged policy, batch 256, target smoothing, HER on the agent's
  transitions, a replay buffer that keeps every transition).
- ``demo_count.csv`` / ``.md`` and ``demo_count.png``: success against the number of demonstrations (the paper does
  not give its count; the presets have 20, Nair et al. 2018 use 100) for ``ours`` and ``rainbow_ddpg``, from the
  labels ``<method>``, ``<method>+demos_50``, ``<method>+demos_100``.

A label's demo count is its preset's with its switches applied (``presets.make_config``); a run given another
count with ``--set demo_episodes=N`` keeps its plain label, so keep such runs in a sweep folder of their own.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddpgfd_core.presets import make_config, split_label
from ddpgfd_core.analysis.tables import caption, markdown_table, mean_ci_cell, table_rows, write_csv

ABLATION_TASK, ABLATION_BASE = "pick_and_place", "ours"
"""The ablation table: every ``ours+...`` variant on this task beside ``ours`` itself."""
SENSITIVITY_SWITCHES = ("demos_50", "demos_100")
"""Switches that vary a quantity the paper leaves open rather than remove a part: not ablations."""
CANDIDATE_SWITCHES = ("avg_policy", "batch_256", "target_smoothing", "her4", "big_buffer")
"""Switches that *add* something (candidates against the policy's swing between evaluations): not ablations;
``table_candidates`` sets them beside ``ours``."""
DEMO_COUNT_METHODS = ("ours", "rainbow_ddpg")
"""The methods whose demo-count sensitivity is reported (the two that learn from demonstrations)."""
DEMO_COUNT_FIELDS = ("task", "method", "label", "demos", "obs", "action_dims", "status", "n_seeds", "n_finished",
                     "seeds", "env_steps", "success_pct", "ci_low_pct", "ci_high_pct", "test_pct",
                     "test_ci_low_pct", "test_ci_high_pct", "n_tested")
"""Columns of ``demo_count.csv``; ``*_pct`` in percent, empty where there is no value."""


SAME_CONFIG_AS: dict[str, str] = {"ours+no_relabel": "rainbow_ddpg"}
"""Ablations whose configuration is another method's preset (``make_config`` gives the same fields apart from the
method's name; ``tests/test_presets.py`` checks it): their row in the ablation table reads that method's runs
rather than training them again. A run is deterministic given its seed and config: ``ours+no_relabel``'s seed 0,
started at ``7886a85``, repeated ``rainbow_ddpg``'s seed-0 evaluations (from ``b24de96``) to the last digit of the
critic loss for its first 3e4 env steps before it was stopped."""


def with_same_config_runs(entries: Sequence[dict[str, Any]], task: str = ABLATION_TASK) -> list[dict[str, Any]]:
    """``entries`` (``results.summarize``'s) plus, for each label of ``SAME_CONFIG_AS`` with no run of its own on
    ``task``, a copy of each entry of its twin method there under that label, with ``same_as`` naming the twin."""
    out = list(entries)
    for label, twin in SAME_CONFIG_AS.items():
        if any(e["task"] == task and e["method"] == label for e in entries):
            continue
        out += [{**e, "method": label, "same_as": twin} for e in entries if e["task"] == task and e["method"] == twin]
    return out


def is_ablation(label: str) -> bool:
    """True for ``ours+<switch>...`` labels whose switches remove a part (no sensitivity switch among them)."""
    method, switches = split_label(label)
    return method == ABLATION_BASE and bool(switches) and not set(switches) & {*SENSITIVITY_SWITCHES,
                                                                                 *CANDIDATE_SWITCHES}


CANDIDATE_BASES = ("ours", "rainbow_ddpg")
"""The methods a candidate is added to: ours, and the baseline, which gets the same change (a fair comparison)."""


def is_candidate(label: str) -> bool:
    """True for ``<base>+<candidate>...`` labels of a ``CANDIDATE_BASES`` method: at least one of
    ``CANDIDATE_SWITCHES``, possibly with a demo count (``ours+demos_100+her4``, Nair et al.'s combination)."""
    method, switches = split_label(label)
    return (method in CANDIDATE_BASES and bool(set(switches) & set(CANDIDATE_SWITCHES))
            and set(switches) <= {*CANDIDATE_SWITCHES, *SENSITIVITY_SWITCHES})


def demo_count(label: str) -> int:
    """The number of demonstrations a method label trains with (its preset's, with its switches)."""
    return make_config(label).train.demo_episodes


def _variant_table(name: str, cells: Sequence[tuple[str, str, int, None]], entries: Sequence[dict[str, Any]],
                   what: str, last_k: int) -> tuple[str, list[dict[str, Any]]]:
    """(Markdown, CSV rows with ``tables.TABLE_FIELDS``) of ``cells`` under the caption "**<Name>.** <what> ..."."""
    rows = table_rows(name, cells, entries)
    return markdown_table(rows, caption(3, what, last_k).replace("**Table 3.**", f"**{name.capitalize()}.**")), rows


def ablation_table(entries: Sequence[dict[str, Any]], action_dims: int = 5,
                   last_k: int = 1) -> tuple[str, list[dict[str, Any]]]:
    """``ours`` and each ``ours+<switch>`` ablation run on ``ABLATION_TASK``: (Markdown, CSV rows with
    ``tables.TABLE_FIELDS``), only the variants that were run, ``ours`` first."""
    entries = with_same_config_runs(entries)
    twins = {e["method"]: e["same_as"] for e in entries if e.get("same_as")}
    labels = sorted({e["method"] for e in entries if e["task"] == ABLATION_TASK and e["action_dims"] == action_dims
                     and is_ablation(e["method"])})
    cells = [(ABLATION_TASK, m, action_dims, None) for m in [ABLATION_BASE, *labels]]
    markdown, rows = _variant_table("ablations", cells, entries, f"Ablations on {ABLATION_TASK}, {action_dims}-D "
                                    f"actions: each ingredient of the paper, and each fidelity fix, switched off in "
                                    f"turn (the paper shows none); a label marked (= method) has that method's "
                                    f"configuration and reads its runs.", last_k)
    for label, twin in twins.items():
        markdown = markdown.replace(f"| {label} |", f"| {label} (= {twin}) |")
        for row in rows:
            if row["method"] == label:
                row["method"] = f"{label} (= {twin})"
    return markdown, rows


CANDIDATE_TASKS = ("pick_and_place", "stack")
"""The tasks of the candidates table (Table 1's): each candidate beside ``ours`` on every task it was run on."""


def candidate_table(entries: Sequence[dict[str, Any]], action_dims: int = 5,
                    last_k: int = 1) -> tuple[str, list[dict[str, Any]]]:
    """Per task of ``CANDIDATE_TASKS`` and base of ``CANDIDATE_BASES`` with a candidate run, the base and each
    ``<base>+<candidate>`` run there, as ``ablation_table``."""
    cells = []
    for task in CANDIDATE_TASKS:
        for base in CANDIDATE_BASES:
            labels = sorted({e["method"] for e in entries if e["task"] == task and e["action_dims"] == action_dims
                             and is_candidate(e["method"]) and split_label(e["method"])[0] == base})
            if labels:
                cells += [(task, m, action_dims, None) for m in [base, *labels]]
    return _variant_table("candidates", cells, entries, f"Candidates against the policy's swing and late fall, "
                          f"{action_dims}-D actions, each added in turn to ours (and to rainbow_ddpg, the same change "
                          f"for the baseline), beside the unchanged method on the same task.", last_k)


def demo_count_rows(entries: Sequence[dict[str, Any]], task: str = ABLATION_TASK,
                    action_dims: int = 5) -> list[dict[str, Any]]:
    """One row per (method of ``DEMO_COUNT_METHODS``, demo count, obs) run on ``task``, sorted by method and
    count, with the statistics of ``results.summarize`` in percent (``DEMO_COUNT_FIELDS``)."""
    wanted = {m: {m, *(f"{m}+{s}" for s in SENSITIVITY_SWITCHES)} for m in DEMO_COUNT_METHODS}
    rows = []
    for e in entries:
        method = split_label(e["method"])[0]
        if e["task"] != task or e["action_dims"] != action_dims or e["method"] not in wanted.get(method, ()):
            continue
        steps = sorted(set(e["env_steps"]))
        row = {"task": task, "method": method, "label": e["method"], "demos": demo_count(e["method"]),
               "obs": e["obs"], "action_dims": action_dims,
               "status": "finished" if e["n_finished"] == e["n_seeds"] else "unfinished",
               "n_seeds": e["n_seeds"], "n_finished": e["n_finished"], "seeds": " ".join(map(str, e["seeds"])),
               "env_steps": str(steps[0]) if len(steps) == 1 else f"{steps[0]}-{steps[-1]}",
               "success_pct": round(100 * e["mean"], 2), "ci_low_pct": round(100 * e["ci_low"], 2),
               "ci_high_pct": round(100 * e["ci_high"], 2), "test_pct": "", "test_ci_low_pct": "",
               "test_ci_high_pct": "", "n_tested": e.get("n_tested", 0)}
        if e.get("n_tested"):
            row.update(test_pct=round(100 * e["test_mean"], 2), test_ci_low_pct=round(100 * e["test_ci_low"], 2),
                       test_ci_high_pct=round(100 * e["test_ci_high"], 2))
        rows.append(row)
    order = {m: i for i, m in enumerate(DEMO_COUNT_METHODS)}
    return sorted(rows, key=lambda r: (order[r["method"]], r["obs"], r["demos"]))


def demo_count_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The demo-count rows as a Markdown table with its caption."""
    lines = ["**Demo count.** Success against the number of scripted demonstrations (the paper does not give its "
             "count; the presets have 20). Final test: each finished seed's last checkpoint on 100 new episodes, "
             "mean over seeds with a 95 % bootstrap CI; last evaluation: 20 episodes.", "",
             "| method | demos | obs | final test: mean [95 % CI] (seeds) | last evaluation: mean [95 % CI] | "
             "seeds (finished) | env steps |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        test = (mean_ci_cell(r["test_pct"], r["test_ci_low_pct"], r["test_ci_high_pct"], r["n_tested"], show_n=True)
                if r["n_tested"] else "")
        last = mean_ci_cell(r["success_pct"], r["ci_low_pct"], r["ci_high_pct"], r["n_seeds"])
        lines.append(f"| {r['method']} | {r['demos']} | {r['obs']} | {test} | {last} | {r['n_seeds']} "
                     f"({r['n_finished']}) | {r['env_steps']} |")
    return "\n".join(lines) + "\n"


def _point(row: dict[str, Any]) -> tuple[float, float, float, str]:
    """(value, low, high, which) in percent: the final test where a seed has one, else the last evaluation."""
    if row.get("n_tested"):
        return row["test_pct"], row["test_ci_low_pct"], row["test_ci_high_pct"], "final test"
    return row["success_pct"], row["ci_low_pct"], row["ci_high_pct"], "last evaluation"


def plot_ablations(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Horizontal bars, one per row of ``ablation_table`` that was run: success (final test, else last
    evaluation) with its 95 % CI over seeds; the dotted line is ``ours``'s value, the grey band its CI."""
    from matplotlib.figure import Figure

    run = [r for r in rows if r["n_seeds"]]
    fig = Figure(figsize=(6.4, 0.9 + 0.38 * max(len(run), 1)))
    ax = fig.subplots()
    for i, r in enumerate(run):
        value, low, high, which = _point(r)
        colour = "tab:red" if r["method"] == ABLATION_BASE else ("tab:grey" if which == "last evaluation"
                                                                 else "tab:blue")
        ax.barh(i, value, color=colour, alpha=0.75)
        ax.errorbar(value, i, xerr=[[value - low], [high - value]], color="black", capsize=3, linewidth=1)
        n = r["n_tested"] or r["n_seeds"]
        ax.text(101, i, f"{n} seed{'s' if n != 1 else ''}" + (", last eval. (unfinished)" if which ==
                                                              "last evaluation" else ""), va="center",
                fontsize="small")
        if r["method"] == ABLATION_BASE:
            ax.axvline(value, color="tab:red", linestyle=":", linewidth=1)
            ax.axvspan(low, high, color="tab:red", alpha=0.08)
    ax.set_yticks(range(len(run)), [r["method"].replace(f"{ABLATION_BASE}+", "- ") for r in run])
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel(f"success rate, % ({ABLATION_TASK}; bars: mean over seeds, whiskers: 95 % CI)")
    ax.set_title("Ablations: one part switched off at a time", fontsize="medium")
    fig.tight_layout()
    fig.subplots_adjust(right=0.66)
    fig.savefig(path, dpi=110)
    return Path(path)


def plot_demo_count(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Success (final test, else last evaluation) against the number of demonstrations, one line per method and
    obs mode, 95 % CI over seeds as whiskers."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.subplots()
    colours = {"ours": "tab:red", "rainbow_ddpg": "tab:blue"}
    for k, (method, obs) in enumerate(sorted({(r["method"], r["obs"]) for r in rows})):
        mine = sorted((r for r in rows if (r["method"], r["obs"]) == (method, obs)), key=lambda r: r["demos"])
        points = [_point(r) for r in mine]
        x = [r["demos"] * 1.03 ** k for r in mine]  # side by side, so the whiskers do not hide each other
        y = [p[0] for p in points]
        ax.errorbar(x, y, yerr=[[p[0] - p[1] for p in points], [p[2] - p[0] for p in points]], marker="o",
                    capsize=3, color=colours.get(method), label=f"{method}, {obs}")
    ax.set_xscale("log")
    counts = sorted({r["demos"] for r in rows})
    ax.set_xticks(counts, [str(c) for c in counts])
    ax.minorticks_off()
    ax.set_ylim(-2, 102)
    ax.set_xlabel("scripted demonstrations")
    ax.set_ylabel("success rate, % (final test where finished)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(f"{ABLATION_TASK}: how many demonstrations", fontsize="medium")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)


def write_variant_results(entries: Sequence[dict[str, Any]], out: str | Path,
                          last_k: int = 1) -> tuple[list[Path], list[str]]:
    """Write the ablation and demo-count tables and figures into ``out`` where such variants were run; returns
    (paths written, Markdown tables)."""
    out = Path(out)
    files: list[Path] = []
    tables: list[str] = []
    if any(e["task"] == ABLATION_TASK and is_ablation(e["method"]) for e in entries):
        markdown, rows = ablation_table(entries, last_k=last_k)
        files += [_write(out / "table_ablations.md", markdown), write_csv(out / "table_ablations.csv", rows),
                  plot_ablations(rows, out / "ablations.png")]
        tables.append(markdown)
    if any(e["task"] in CANDIDATE_TASKS and is_candidate(e["method"]) for e in entries):
        markdown, rows = candidate_table(entries, last_k=last_k)
        files += [_write(out / "table_candidates.md", markdown),
                  write_csv(out / "table_candidates.csv", rows)]
        tables.append(markdown)
    rows = demo_count_rows(entries)
    if len({r["demos"] for r in rows}) > 1:
        markdown = demo_count_markdown(rows)
        files += [_write(out / "demo_count.md", markdown), write_csv(out / "demo_count.csv", rows, DEMO_COUNT_FIELDS),
                  plot_demo_count(rows, out / "demo_count.png")]
        tables.append(markdown)
    return files, tables


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


__all__ = ["ABLATION_BASE", "ABLATION_TASK", "CANDIDATE_SWITCHES", "DEMO_COUNT_FIELDS", "DEMO_COUNT_METHODS",
           "SAME_CONFIG_AS", "SENSITIVITY_SWITCHES", "CANDIDATE_BASES", "CANDIDATE_TASKS", "ablation_table", "candidate_table", "is_candidate", "demo_count", "demo_count_markdown", "demo_count_rows", "is_ablation",
           "plot_ablations", "plot_demo_count", "with_same_config_runs", "write_variant_results"]
