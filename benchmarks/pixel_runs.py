"""Pixel runs side by side: what each actor saw, how its encoder learned, how fast it stepped, what it reached.

    python -m benchmarks.pixel_runs --runs data/runs/pixels_frozen_robot_goal data/runs/pixels_frozen_full_state \
        data/runs/pixels_end_to_end_full_state [--out data/results/pixel_runs.json]

Each ``--runs`` entry is an archive root (``python -m ddpgfd_core archive``) or a run folder; every run below it
becomes a row: its reading of the actor's input (``AgentConfig.actor_inputs``), its encoder (``encoder``), the env
steps it made in its wall-clock budget and their rate, the commit it was started from (``provenance.json``) (env steps over the wall clock its metrics log, detection
pre-training, pre-training and evaluations included), its best and last 20-episode evaluations, its final test (100
new episodes) and the detection errors it logged at its end. Beside the JSON: ``pixel_runs_detection.csv`` and
``.png``, the object, gripper and goal errors of every run against env steps (the paper's Fig. 4b; errors on the
run's own training batches, in cm).

The runs' configurations may differ only in these fields and the seed; a difference in any other field is reported
beside the table (``other_differences``; fields in which the rows' methods' own presets differ are what makes them
different methods and are not listed), so that a row is never compared with one that changed something else.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path
from typing import Any

from benchmarks.record import provenance, write_json
from ddpgfd_core.presets import RunConfig
from ddpgfd_core.analysis.results import find_runs
from ddpgfd_core.run.runs import FINAL_TEST_NAME, git_commit, read_config, read_metrics, run_provenance

COMPARED = {("agent", "actor_inputs"), ("agent", "encoder"), ("agent", "bf16_encoder"), ("train", "seed")}
"""The configuration fields the rows are meant to differ in. ``bf16_encoder`` (the encoder's convolutions under
bf16 autocast) is resolved from the machine a run started on, so runs of one configuration on different CPUs may
differ in it: it is a column of the table and part of a seed group's key, never averaged over."""
DET = (("object", "det_err_object"), ("gripper", "det_err_gripper"), ("goal", "det_err_target"))


def run_row(folder: Path) -> dict[str, Any]:
    """One run's row (see the module docstring)."""
    cfg = read_config(folder)
    rows = read_metrics(folder / "metrics.jsonl")
    evals = [r for r in rows if r.get("kind") == "eval"]
    if not evals:
        raise SystemExit(f"{str(folder)!r} logged no evaluation; pass finished pixel runs.")
    final = folder / FINAL_TEST_NAME
    test = json.loads(final.read_text()) if final.exists() else None
    last = evals[-1]
    return {
        "run": str(folder), "method": cfg.get("method", "ours"), "actor_inputs": cfg["agent"].get("actor_inputs", "robot"),
        "encoder": cfg["agent"].get("encoder", "end_to_end"), "seed": cfg["train"]["seed"],
        "bf16_encoder": bool(RunConfig.from_dict(cfg).agent.bf16_encoder),
        "run_commit": run_provenance(folder).get("commit", "unknown"),
        "env_steps": last["env_steps"], "wall_s": last["wall_s"], "env_steps_per_s": last["env_steps"] / last["wall_s"],
        "best_eval": max(r["success_rate"] for r in evals), "last_eval": last["success_rate"],
        "final_test": None if test is None else test["success_rate"],
        "final_test_episodes": None if test is None else test["episodes"],
        "det_errors_cm": {name: 100.0 * last[key] for name, key in DET if key in last},
        "curve": [{"env_steps": r["env_steps"], "success_rate": r["success_rate"],
                   **{name: 100.0 * r[key] for name, key in DET if key in r}} for r in evals],
        "config": cfg,
    }


def other_differences(rows: list[dict[str, Any]]) -> list[str]:
    """``section.field`` of every configuration field outside ``COMPARED`` whose value differs between rows, leaving
    out the fields in which the rows' methods' own presets differ (what makes ``aac`` another method than ``ours``
    is not a difference a run made): what remains is what a run changed by hand."""
    from ddpgfd_core.presets import make_config

    out = []
    first = rows[0]["config"]
    for r in rows:  # the effective configuration: a field an older run lacks as the value that reproduced it
        try:
            r["config"] = RunConfig.from_dict(r["config"]).to_dict()
        except ValueError:
            pass
    env = first.get("env", {}) if first else {}
    try:
        presets = [make_config(m, task=env.get("task", "pick_and_place"), obs=env.get("obs", "pixels"),
                               action_dims=env.get("action_dims", 5)).to_dict() for m in sorted({r["method"] for r in rows})]
    except ValueError:
        presets = []
    for section in ("env", "agent", "replay", "train"):
        for key in sorted({k for r in rows for k in r["config"].get(section, {})}):
            if (section, key) in COMPARED:
                continue
            if len({repr(p[section].get(key)) for p in presets}) > 1:  # the methods' presets set it apart
                continue
            values = {repr(r["config"].get(section, {}).get(key)) for r in rows}
            if len(values) > 1:
                out.append(f"{section}.{key}")
    return out if first else []


def seed_groups(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows of one method, actor input, encoder and encoder precision over two or more seeds: the mean of their final
    tests and their range (three seeds give a range, not an interval: chapter 10). A run whose key no other run
    shares stays a row of the table and joins no group."""
    groups: dict[tuple[str, str, str, bool], list[dict[str, Any]]] = {}
    for r in rows:
        if r["final_test"] is not None:
            groups.setdefault((r["method"], r["actor_inputs"], r["encoder"], r["bf16_encoder"]), []).append(r)
    out = []
    for (method, inputs, encoder, bf16), members in groups.items():
        if len(members) < 2:
            continue
        tests = [m["final_test"] for m in members]
        out.append({"method": method, "actor_inputs": inputs, "encoder": encoder, "bf16_encoder": bf16,
                    "seeds": sorted(m["seed"] for m in members), "final_test_mean": sum(tests) / len(tests),
                    "final_test_min": min(tests), "final_test_max": max(tests),
                    "env_steps_mean": sum(m["env_steps"] for m in members) / len(members)})
    return out


def markdown(rows: list[dict[str, Any]], differences: list[str]) -> str:
    lines = ["| method | actor inputs | encoder | encoder convs | seed | env steps in budget | env steps/s (all of the run) | best of 20 | last of 20 | "
             "final test | detection errors at the end (cm): object, gripper, goal | run commit |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        e = r["det_errors_cm"]
        test = "-" if r["final_test"] is None else f"{100 * r['final_test']:.0f} % of {r['final_test_episodes']}"
        convs = "bf16" if r["bf16_encoder"] else "float32"
        lines.append(f"| {r['method']} | {r['actor_inputs']} | {r['encoder']} | {convs} | {r['seed']} | {r['env_steps']:,} | "
                     f"{r['env_steps_per_s']:.1f} | {100 * r['best_eval']:.0f} % | {100 * r['last_eval']:.0f} % | {test} | "
                     f"{e.get('object', float('nan')):.1f}, {e.get('gripper', float('nan')):.1f}, "
                     f"{e.get('goal', float('nan')):.1f} | `{str(r.get('run_commit', 'unknown'))[:7]}` |")
    lines.append("")
    for g in seed_groups(rows):
        lines.append(f"Over seeds {', '.join(map(str, g['seeds']))} of {g['method']}, {g['actor_inputs']}, "
                     f"{g['encoder']}, {'bf16' if g['bf16_encoder'] else 'float32'} convs: final test {100 * g['final_test_mean']:.0f} % on average (from "
                     f"{100 * g['final_test_min']:.0f} to {100 * g['final_test_max']:.0f} %), "
                     f"{g['env_steps_mean']:,.0f} env steps on average.")
        lines.append("")
    lines.append("Other configuration fields that differ between the rows (beyond what the methods' presets set apart): "
                 + (", ".join(f"`{d}`" for d in differences) if differences else "none."))
    return "\n".join(lines)


def write_figure(rows: list[dict[str, Any]], stem: str) -> None:
    """``stem.csv`` (one line per run and evaluation) and ``stem.png`` (three panels, one per position)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(stem + ".csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run", "actor_inputs", "encoder", "seed", "env_steps", "success_rate", "object_cm", "gripper_cm",
                    "goal_cm"])
        for r in rows:
            for c in r["curve"]:
                w.writerow([r["run"], r["actor_inputs"], r["encoder"], r["seed"], c["env_steps"], c["success_rate"],
                            *(f"{c[n]:.3f}" if n in c else "" for n, _ in DET)])
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), sharey=True)
    for ax, (name, _) in zip(axes, DET):
        for r in rows:
            xs = [c["env_steps"] for c in r["curve"] if name in c]
            ax.plot(xs, [c[name] for c in r["curve"] if name in c],
                    label=f"{r['actor_inputs']}, {r['encoder']}, seed {r['seed']}")
        ax.set_title(f"{name} error")
        ax.set_xlabel("env steps")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("mean error on training batches (cm)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Detection errors during pixel runs (Fig. 4b)")
    fig.tight_layout()
    fig.savefig(stem + ".png", dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", required=True, help="archive roots or run folders of pixel runs")
    parser.add_argument("--out", default=os.path.join("data", "results", "pixel_runs.json"), help="results JSON")
    args = parser.parse_args()
    folders = [r.folder for root in args.runs for r in find_runs(root)]
    if not folders:
        raise SystemExit(f"no run folder below {args.runs}; pass archive roots or run folders.")
    rows = [run_row(f) for f in folders]
    if any(r["config"]["env"]["obs"] != "pixels" for r in rows):
        raise SystemExit("every run must be a pixel run (env.obs = 'pixels').")
    differences = other_differences(rows)
    table = markdown(rows, differences)
    print(table)
    write_figure(rows, os.path.splitext(args.out)[0] + "_detection")
    record = provenance("pixel_runs.py", git_commit(), runs=[{k: v for k, v in r.items() if k != "config"} for r in rows],
                        seed_groups=seed_groups(rows), other_differences=differences, markdown=table)
    write_json(args.out, record)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
