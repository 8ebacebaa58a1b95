"""How long a run takes to reach a success rate: env steps and wall-clock minutes to its first evaluation at or
above a threshold (the fidelity issue's goal: pick-and-place at 95 % within 30 minutes per run on the 2-core
machine).

``results.aggregate`` writes ``time_to_95.md`` / ``.csv`` for every finished Table 1 run (state observations,
5-D actions) beside the tables. The minutes are the run's own ``wall_s`` (training, its periodic evaluations and
checkpoints; a resumed run's segments added up), so they depend on the machine and on what else ran on it: the
table's caption says so, and the README states the load under which the shipped runs trained. One 20-episode
evaluation at 95 % (19 of 20) is a noisy event: ``reached`` marks the first, not a rate the run then keeps; the
final test beside it says where the run ended.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ddpgfd_core.analysis.tables import write_csv

TIME_TO_THRESHOLD = 0.95
"""The success rate the table times: the paper's pick-and-place number for its method."""
TIME_TO_FIELDS = ("task", "method", "obs", "action_dims", "seed", "threshold_pct", "reached", "env_steps_to",
                  "minutes_to", "run_env_steps", "run_minutes", "final_test_pct", "cpu")
"""Columns of ``time_to_95.csv``: ``env_steps_to`` / ``minutes_to`` empty where the run never reached it; ``cpu``
the CPU model the run started on (its ``provenance.json``; runs started before it was recorded say so)."""

CPU_NOT_RECORDED = "not recorded"


def run_cpu(folder: Path) -> str:
    """The CPU model in a run folder's ``provenance.json`` (``machine.cpu_model``), or ``CPU_NOT_RECORDED``."""
    from ddpgfd_core.run.runs import run_provenance

    try:
        machine = run_provenance(folder).get("machine") or {}
    except (OSError, ValueError):
        return CPU_NOT_RECORDED
    return str(machine.get("cpu_model") or CPU_NOT_RECORDED)


def time_to_success(runs: Iterable[Any], threshold: float = TIME_TO_THRESHOLD,
                    tasks: Sequence[str] = ("pick_and_place", "stack")) -> list[dict[str, Any]]:
    """One row per finished run (``results.RunRecord``) of ``tasks`` with state observations and 5-D actions:
    env steps and minutes at its first evaluation with success rate >= ``threshold``, and its whole length."""
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold={threshold!r} is not allowed; use a success rate in (0, 1].")
    rows = []
    for r in sorted(runs, key=lambda r: (r.task, r.method, r.seed)):
        if r.task not in tasks or r.obs != "state" or r.action_dims != 5 or not r.finished:
            continue
        first = next((e for e in r.evals if float(e["success_rate"]) >= threshold), None)
        last = r.evals[-1]
        rows.append({
            "task": r.task, "method": r.method, "obs": r.obs, "action_dims": r.action_dims, "seed": r.seed,
            "threshold_pct": round(100 * threshold), "reached": first is not None,
            "env_steps_to": "" if first is None else int(first["env_steps"]),
            "minutes_to": "" if first is None or "wall_s" not in first else round(float(first["wall_s"]) / 60, 1),
            "run_env_steps": int(last["env_steps"]),
            "run_minutes": round(float(last.get("wall_s", float("nan"))) / 60, 1),
            "final_test_pct": "" if r.final_test is None else round(100 * r.final_test),
            "cpu": run_cpu(Path(r.folder)),
        })
    return rows


def time_to_markdown(rows: Sequence[dict[str, Any]], threshold: float = TIME_TO_THRESHOLD) -> str:
    """``time_to_success``'s rows as a Markdown table with its caption."""
    pct = round(100 * threshold)
    lines = [f"**Time to {pct} %.** Each finished run's first 20-episode evaluation at or above {pct} % success: env "
             f"steps and wall-clock minutes of the run's own training time (periodic evaluations and checkpoints "
             f"included) on the machine (CPU: as its provenance.json records it) and under the load it ran with; "
             f"\"never\" where no evaluation reached it. "
             f"One evaluation at {pct} % is a noisy event (the final test, 100 new episodes, says where the run "
             f"ended).", "",
             "| task | method | seed | env steps to " + f"{pct} % | minutes to {pct} % | run: env steps | run: minutes"
             " | final test | CPU |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        steps = f"{r['env_steps_to']:,}" if r["reached"] else "never"
        minutes = "never" if not r["reached"] else (r["minutes_to"] if r["minutes_to"] != "" else "-")
        test = "-" if r["final_test_pct"] == "" else f"{r['final_test_pct']} %"
        lines.append(f"| {r['task']} | {r['method']} | {r['seed']} | {steps} | {minutes} | {r['run_env_steps']:,} | "
                     f"{r['run_minutes']} | {test} | {r['cpu']} |")
    return "\n".join(lines) + "\n"


def write_time_to(runs: Iterable[Any], out: str | Path,
                  threshold: float = TIME_TO_THRESHOLD) -> tuple[list[Path], list[str]]:
    """Write ``time_to_<pct>.md`` / ``.csv`` into ``out`` when a finished Table 1 run exists; returns (paths
    written, Markdown tables)."""

    rows = time_to_success(runs, threshold)
    if not rows:
        return [], []
    out, pct = Path(out), round(100 * threshold)
    markdown = time_to_markdown(rows, threshold)
    (out / f"time_to_{pct}.md").write_text(markdown)
    return [out / f"time_to_{pct}.md", write_csv(out / f"time_to_{pct}.csv", rows, TIME_TO_FIELDS)], [markdown]


__all__ = ["TIME_TO_FIELDS", "TIME_TO_THRESHOLD", "time_to_markdown", "time_to_success", "write_time_to"]
