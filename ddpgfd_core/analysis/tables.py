"""The results tables' rows, Markdown and CSV: one home for how a table row of seeds is built and written, used by
Tables 1 and 2 (``results``), the ablation, candidate and demo-count tables (``ablations``) and the time-to-success
table (``wallclock``).

A row holds, for one (task, method, obs, action dims), the mean over seeds of the last evaluation with its bootstrap
interval, the paper's number, the final test's mean and interval and the IQM (``TABLE_FIELDS``, percent); a cell
reads "95 % [91, 97]", or "1 % (1 seed: no CI)" where a single seed has no interval.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddpgfd_core.run.runs import FINAL_TEST_EPISODES

NOT_RUN = "not run"
"""The status of a table cell with no evaluated run."""
TABLE_FIELDS = ("table", "task", "method", "obs", "action_dims", "status", "success_pct", "ci_low_pct",
                "ci_high_pct", "paper_pct", "iqm_pct", "n_seeds", "n_finished", "seeds", "env_steps", "test_pct",
                "test_ci_low_pct", "test_ci_high_pct", "n_tested")
"""Columns of ``table1.csv`` / ``table2.csv``; ``*_pct`` in percent, empty where there is no value."""


SAME_AGENT_IN_STATE_MODE: dict[str, str] = {"aac": "her"}
"""Methods whose state-mode configuration is another method's (AAC's asymmetry needs a pixel actor: with state
observations both networks see the full state and AAC is HER). Their state rows point to that method's row instead of
spending compute on the same agent twice; ``tests/test_results.py`` checks the configurations really are equal."""


def mean_ci_cell(mean_pct: float, low_pct: float, high_pct: float, n_seeds: int, *, show_n: bool = False) -> str:
    """A table cell for a mean over seeds in percent: "95 % [91, 97]" (with ``show_n``, "95 % [91, 97] (3)"), or
    "1 % (1 seed: no CI)" where a single seed gives a bootstrap interval of width zero that would read as certainty."""
    if n_seeds == 1:
        return f"{mean_pct:.0f} % (1 seed: no CI)"
    return f"{mean_pct:.0f} % [{low_pct:.0f}, {high_pct:.0f}]" + (f" ({n_seeds})" if show_n else "")


def table_rows(table: str, cells: Sequence[tuple[str, str, int, float | None]],
                entries: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One CSV row per (task, method, action_dims, paper %) cell and obs mode present (a "not run" row if none)."""
    rows = []
    for task, method, dims, paper in cells:
        found = sorted((e for e in entries if (e["task"], e["method"], e["action_dims"]) == (task, method, dims)),
                       key=lambda e: e["obs"])
        base = {"table": table, "task": task, "method": method, "action_dims": dims,
                "paper_pct": "" if paper is None else paper, "test_pct": "", "test_ci_low_pct": "",
                "test_ci_high_pct": "", "n_tested": 0}
        same = SAME_AGENT_IN_STATE_MODE.get(method)
        pointer = same is not None and not any(e["obs"] == "state" for e in found) and any(
            (e["task"], e["method"], e["action_dims"], e["obs"]) == (task, same, dims, "state") for e in entries)
        if pointer:  # the state row is another method's row: say so rather than "not run"
            rows.append({**base, "obs": "state", "status": f"same agent as {same}", "success_pct": "",
                         "ci_low_pct": "", "ci_high_pct": "", "iqm_pct": "", "n_seeds": 0, "n_finished": 0,
                         "seeds": "", "env_steps": ""})
        if not found and not pointer:
            rows.append({**base, "obs": "", "status": NOT_RUN, "success_pct": "", "ci_low_pct": "",
                         "ci_high_pct": "", "iqm_pct": "", "n_seeds": 0, "n_finished": 0, "seeds": "",
                         "env_steps": ""})
        for e in found:
            steps = sorted(set(e["env_steps"]))
            budgets = sorted({b for b in e.get("budget_hours", []) if b is not None})
            budget = f" ({'/'.join(f'{b:g}' for b in budgets)} h budget)" if budgets else ""
            rows.append({**base, "obs": e["obs"],
                         "status": "finished" if e["n_finished"] == e["n_seeds"] else "unfinished",
                         "success_pct": round(100 * e["mean"], 2), "ci_low_pct": round(100 * e["ci_low"], 2),
                         "ci_high_pct": round(100 * e["ci_high"], 2), "iqm_pct": round(100 * e["iqm"], 2),
                         "n_seeds": e["n_seeds"], "n_finished": e["n_finished"],
                         "seeds": " ".join(str(s) for s in e["seeds"]),
                         "env_steps": (str(steps[0]) if len(steps) == 1 else f"{steps[0]}-{steps[-1]}") + budget})
            if e.get("n_tested"):
                rows[-1].update(test_pct=round(100 * e["test_mean"], 2), n_tested=e["n_tested"],
                                test_ci_low_pct=round(100 * e["test_ci_low"], 2),
                                test_ci_high_pct=round(100 * e["test_ci_high"], 2))
    return rows


def markdown_table(rows: Sequence[dict[str, Any]], title: str) -> str:
    """The Markdown of ``table_rows``' rows under ``title`` (a caption): last evaluation, paper, final test, IQM."""
    lines = [title, "",
             "| task | method | obs | actions | reproduced: mean [95 % CI] | paper | final test: mean [95 % CI] "
             "(seeds) | IQM | seeds (finished) | env steps |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        paper = "-" if r["paper_pct"] == "" else f"{r['paper_pct']:.0f} %"
        if r["status"] == NOT_RUN or r["status"].startswith("same agent as"):
            ours, iqm_cell, seeds, steps = r["status"], "", "0", ""
            if r["status"] != NOT_RUN:
                ours = f"{r['status']} (see its row)"
        else:
            ours = mean_ci_cell(r["success_pct"], r["ci_low_pct"], r["ci_high_pct"], r["n_seeds"])
            iqm_cell = f"{r['iqm_pct']:.0f} %"
            seeds = f"{r['n_seeds']} ({r['n_finished']})"
            steps = r["env_steps"]
        test = (mean_ci_cell(r["test_pct"], r["test_ci_low_pct"], r["test_ci_high_pct"], r["n_tested"], show_n=True)
                if r["n_tested"] else "")
        lines.append(f"| {r['task']} | {r['method']} | {r['obs'] or '-'} | {r['action_dims']}-D | {ours} | {paper} "
                     f"| {test} | {iqm_cell} | {seeds} | {steps} |")
    return "\n".join(lines) + "\n"


def caption(number: int, what: str, last_k: int) -> str:
    """The caption of a results table: what each column means, for ``last_k`` evaluations per seed."""
    final = "the last evaluation" if last_k == 1 else f"the mean of the last {last_k} evaluations"
    return (f"**Table {number}.** {what} Reproduced: final success rate of the deterministic policy ({final} of "
            f"each seed, 20 episodes), mean across seeds with a 95 % percentile bootstrap CI over seeds (none for a "
            f"single seed); final test: each finished seed's last checkpoint on {FINAL_TEST_EPISODES} new episodes, the same statistics "
            f"(how many seeds in brackets); IQM = interquartile mean of the final successes across seeds; seeds "
            f"(finished) counts the seeds evaluated and how many reached their step budget. \"{NOT_RUN}\": no "
            f"evaluated run.")


def write_csv(path: Path, rows: Sequence[dict[str, Any]], fields: Sequence[str] = TABLE_FIELDS) -> Path:
    """``rows`` as a CSV file with the columns ``fields`` (a table's ``TABLE_FIELDS`` by default)."""
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fields))
        writer.writeheader()
        writer.writerows(rows)
    return path


__all__ = ["caption", "markdown_table", "mean_ci_cell", "NOT_RUN", "SAME_AGENT_IN_STATE_MODE", "TABLE_FIELDS",
           "table_rows", "write_csv"]
