"""Success rates of the scripted demonstrators, per task and action space, on seeds not used in development.

    python benchmarks/demonstrators.py [--episodes 200] [--seed 31337] [--out data/results/demonstrators.json]

Episode seeds come from ``ddpgfd_core.demos.episode_seeds(seed, episodes)``; development used seeds 0-3000 and
2024. Success is ``info["is_success"]`` at the last step of the episode (the paper's "after rollouts ending").
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from benchmarks.record import provenance, write_json  # noqa: E402
from ddpgfd_core.demos import collect_demos, git_commit  # noqa: E402

CONFIGS: list[tuple[str, int, dict]] = [
    ("pick_and_place", 5, {}),
    ("pick_and_place", 4, {}),
    ("pick_and_place", 4, {"object_yaw_range": 0.0}),
    ("stack", 5, {}),
    ("stack", 4, {}),
    ("irregular", 5, {}),
    ("irregular", 4, {}),
    ("irregular", 5, {"split": "test"}),
    ("irregular", 4, {"split": "test"}),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=31337)
    parser.add_argument("--out", default=os.path.join("data", "results", "demonstrators.json"))
    args = parser.parse_args()
    commit = git_commit()  # read before the run, while the tree is the one measured
    rows = []
    for task, dims, kwargs in CONFIGS:
        start = time.perf_counter()
        demos = collect_demos(task, dims, args.episodes, args.seed, **kwargs)
        steps = sum(len(e) for e in demos.episodes)
        rows.append(
            {
                "task": task,
                "action_dims": dims,
                "env_kwargs": kwargs,
                "episodes": args.episodes,
                "successes": int(sum(e.success for e in demos.episodes)),
                "success_rate": demos.success_rate,
                "mean_steps": steps / args.episodes,
                "wall_s": time.perf_counter() - start,
            }
        )
        r = rows[-1]
        print(f"{task} {dims}-D {kwargs or ''}: {r['successes']}/{args.episodes} = {r['success_rate']:.3f}", flush=True)
    lines = ["| task | actions | variant | success (of %d) |" % args.episodes, "|---|---|---|---|"]
    for r in rows:
        variant = ", ".join(f"{k}={v}" for k, v in r["env_kwargs"].items()) or "default"
        lines.append(f"| {r['task']} | {r['action_dims']}-D | {variant} | {100 * r['success_rate']:.1f} % |")
    table = "\n".join(lines)
    print(table)
    record = provenance("demonstrators.py", commit, seed=args.seed, results=rows, markdown=table)
    write_json(args.out, record)

if __name__ == "__main__":
    main()
