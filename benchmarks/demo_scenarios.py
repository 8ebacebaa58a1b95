"""Does a trained policy generalise, or does it only master the scenarios its demos showed it?

    python -m benchmarks.demo_scenarios --runs runs/sweep/irregular_ours_state_4d_s0 \\
        runs/sweep/pick_and_place_ours_state_5d_s0 [--prefixes 0 10 20 30 40] [--out data/results/demo_scenarios.json]

A run with demo resets trains on two kinds of episode: fresh ones (a new seed: new object, new positions) and
ones that start inside one of its demos (the demo's seed, then the first k demo actions). For each run folder this
measures the deterministic policy of its last checkpoint on both:

- *demo scenarios*: every demo episode the run read (``demo_episodes`` of its file, failures dropped), reset with
  the demo's seed, the first k demo actions replayed, then the policy acts for the rest of the horizon (k = 0: the
  demo's initial state, which the demonstrator solved);
- *fresh*: the run's final test (``results.final_test``: 100 new evaluation seeds, cached in the run folder).

A policy that solves pick-and-place about as often from demo scenarios as from fresh ones has learned the task; one
that solves its demo scenarios far more often than fresh ones has learned those scenarios. Writes a JSON record
(command, commit, machine, checkpoint sha256 of every run) and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from benchmarks.record import finished_runs, provenance, write_json  # noqa: E402
from ddpgfd_core.run.runs import CHECKPOINT_NAME, git_commit  # noqa: E402
from ddpgfd_core.analysis.results import final_test  # noqa: E402
from ddpgfd_core.run.train import load_agent, load_demo_episodes, make_env, run_episode  # noqa: E402


def demo_scenario_success(folder: Path, prefixes: list[int]) -> dict[str, object]:
    """Success of the run's last checkpoint from each demo's state after k demo actions, for k in ``prefixes``."""
    agent, cfg = load_agent(folder / CHECKPOINT_NAME)
    env = make_env(cfg)
    demos = load_demo_episodes(cfg, with_images=False)
    if not demos:
        raise SystemExit(f"{str(folder)!r} trained without demos, so it has no demo scenarios to test.")
    shortest = min(len(d) for d in demos)
    rows = []
    for k in prefixes:
        if not 0 <= k < shortest:
            raise SystemExit(f"prefix {k} is not shorter than every demo ({shortest} steps).")
        wins = [run_episode(agent, env, int(d.seed), d.actions[:k])[0] for d in demos]
        rows.append({"prefix": k, "episodes": len(wins), "success_rate": float(np.mean(wins))})
    env.close()
    return {"config": {"task": cfg.env.task, "method": cfg.method, "obs": cfg.env.obs,
                       "action_dims": cfg.env.action_dims, "seed": cfg.train.seed,
                       "demo_episodes": cfg.train.demo_episodes}, "demo_scenarios": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", required=True, help="finished run folders (with checkpoint.pt)")
    parser.add_argument("--prefixes", type=int, nargs="+", default=[0, 10, 20, 30, 40])
    parser.add_argument("--out", default=os.path.join("data", "results", "demo_scenarios.json"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    commit = git_commit()
    results = []
    for folder in finished_runs(args.runs):
        row = demo_scenario_success(folder, args.prefixes)
        fresh = final_test(folder, int(row["config"]["seed"]))  # type: ignore[index]
        assert fresh is not None
        row.update(run=folder.name, checkpoint_sha256=fresh["checkpoint_sha256"],
                   fresh={"episodes": fresh["episodes"], "success_rate": fresh["success_rate"]})
        results.append(row)
        print(json.dumps({"run": row["run"], "fresh": row["fresh"]["success_rate"],
                          "demo": [r["success_rate"] for r in row["demo_scenarios"]]}), flush=True)
    header = "| run | fresh (final test) | " + " | ".join(f"demo scenario, k = {k}" for k in args.prefixes) + " |"
    lines = [header, "|---" * (2 + len(args.prefixes)) + "|"]
    for r in results:
        demo = " | ".join(f"{d['success_rate']:.0%} of {d['episodes']}" for d in r["demo_scenarios"])
        lines.append(f"| {r['run']} | {r['fresh']['success_rate']:.0%} of {r['fresh']['episodes']} | {demo} |")
    markdown = "\n".join(lines).replace("%", " %")
    print(markdown)
    seeds = sorted({int(r["config"]["seed"]) for r in results})  # type: ignore[index]
    write_json(args.out, {**provenance("demo_scenarios.py", commit, seeds=seeds, prefixes=args.prefixes), "runs": results,
                          "markdown": markdown})


if __name__ == "__main__":
    main()
