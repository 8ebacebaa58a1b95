"""What the preset's runs logged on the objects of Table 2, beside pick-and-place and the variants that learn them.

    python -m benchmarks.preset_diagnostics [--root data/runs/fidelity data/runs/irregular_hyp]
        [--out data/results/preset_diagnostics.json]

Reads the archived runs' ``metrics.jsonl`` (through ``ddpgfd_core.run.runs``; no training, no simulator) and, per
group of seeds (task, label, action dims), averages over seeds at a few env steps the quantities a run logs at each
evaluation: success on the evaluation episodes and on the training episodes, the demo share of the sampled
batches, the Q-filter's pass rate and the BC loss on demo rows, the critics' mean Q and their value of the demo
actions against the actor's own (``q_demo`` / ``q_pi_demo``), the 1-step critic loss, and the share of training
episodes that lost the object. The question it answers (before any tuning): at the same steps, where does the
preset on irregular and elongated objects part from the preset on pick-and-place, and from the variant with 100
demos and HER on agent transitions (and, on the elongated set, from each of the two alone)?
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.record import provenance, write_json
from ddpgfd_core.presets import RunConfig
from ddpgfd_core.run.runs import eval_lines, git_commit, read_config, read_metrics

FIELDS = ("success_rate", "train_success_rate", "demo_fraction", "q_filter_pass", "actor_bc", "q_mean", "q_demo",
          "q_pi_demo", "critic_loss_1", "episodes_lost")
"""Logged quantities compared (an evaluation line's means over the env steps since the last one)."""
STEPS = (10_000, 20_000, 50_000, 100_000, 200_000)
GROUPS = (
    ("pick_and_place", "ours", 5), ("irregular", "ours", 5), ("irregular", "ours", 4),
    ("irregular", "ours+her4", 5), ("irregular", "ours+demos_100", 5),
    ("irregular", "ours+demos_100+her4", 5), ("irregular", "ours+demos_100+her4", 4),
    ("elongated", "ours", 5), ("elongated", "ours+demos_100", 5), ("elongated", "ours+her4", 5),
    ("elongated", "ours+demos_100+her4", 5), ("elongated", "ours", 4), ("elongated", "ours+demos_100", 4),
    ("elongated", "ours+demos_100+her4", 4),
)
"""(task, run label, action dims) groups read, in the order of the table."""


def group_runs(roots: list[Path]) -> dict[tuple[str, str, int], list[list[dict[str, Any]]]]:
    """Evaluation lines of every state run below the ``roots``, grouped by (task, label, action dims)."""
    out: dict[tuple[str, str, int], list[list[dict[str, Any]]]] = {}
    for folder in sorted(p for root in roots for p in root.iterdir() if p.is_dir()):
        config = read_config(folder)
        if config is None:
            continue
        cfg = RunConfig.from_dict(config)
        if cfg.env.obs != "state":
            continue
        out.setdefault((cfg.env.task, cfg.label, cfg.env.action_dims), []).append(eval_lines(read_metrics(folder)))
    return out


def at_steps(seeds: list[list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per step of ``STEPS`` that every seed reached: the mean over seeds of each field (None if unlogged)."""
    rows = []
    for step in STEPS:
        lines = [next((e for e in evals if e["env_steps"] == step), None) for evals in seeds]
        if any(line is None for line in lines):
            continue
        row: dict[str, Any] = {"env_steps": step}
        for key in FIELDS:
            values = [line.get(key) for line in lines]
            row[key] = None if any(v is None for v in values) else float(np.mean(values))
        rows.append(row)
    return rows


def markdown(groups: list[dict[str, Any]]) -> str:
    head = ("| task | label | A | seeds | env steps | success | train success | demo share | Q-filter pass | "
            "actor_bc | Q mean | Q(s, a_D) | Q(s, pi(s)) on demo rows | critic loss (1-step) | episodes lost |")
    lines = [head, "|" + "---|" * 15]
    fmt = {"success_rate": "{:.2f}", "train_success_rate": "{:.2f}", "demo_fraction": "{:.2f}",
           "q_filter_pass": "{:.2f}", "actor_bc": "{:.3f}", "q_mean": "{:.1f}", "q_demo": "{:.1f}",
           "q_pi_demo": "{:.1f}", "critic_loss_1": "{:.2f}", "episodes_lost": "{:.2f}"}
    for g in groups:
        for row in g["rows"]:
            cells = ["-" if row[k] is None else fmt[k].format(row[k]) for k in FIELDS]
            lines.append(f"| {g['task']} | {g['label']} | {g['action_dims']} | {g['seeds']} | {row['env_steps']} | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", nargs="+", default=["data/runs/fidelity", "data/runs/irregular_hyp"],
                        help="folders of archived run folders")
    parser.add_argument("--out", default="data/results/preset_diagnostics.json")
    args = parser.parse_args()
    roots = [Path(r) for r in args.root]
    for root in roots:
        if not root.is_dir():
            raise SystemExit(f"--root {str(root)!r} is not a folder of run folders.")
    found = group_runs(roots)
    groups = []
    for task, label, dims in GROUPS:
        seeds = found.get((task, label, dims))
        if seeds:
            groups.append({"task": task, "label": label, "action_dims": dims, "seeds": len(seeds),
                           "rows": at_steps(seeds)})
    record = provenance(os.path.basename(__file__), git_commit(), roots=[str(r) for r in roots], steps=list(STEPS),
                        fields=list(FIELDS), groups=groups, markdown=markdown(groups))
    write_json(Path(args.out), record)
    print(record["markdown"])


if __name__ == "__main__":
    main()
