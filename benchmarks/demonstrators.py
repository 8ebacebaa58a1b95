"""Success rates of the scripted demonstrators, per task and action space, on seeds not used in development.

    python -m benchmarks.demonstrators [--episodes 200] [--seed 31337] [--out data/results/demonstrators.json]

Episode seeds come from ``ddpgfd_core.run.demos.episode_seeds(seed, episodes)``; development used seeds 0-3000 and
2024. Success is ``info["is_success"]`` at the last step of the episode (the paper's "after rollouts ending").

For irregular objects it also measures the grasp geometry behind the paper's Table 2: in how many episodes the
object, as it lies after settling, is wider than the open fingers (``OPEN_GAP``) across the grasp the demonstrator
makes (yaw 0 with 4-D actions, the object's narrowest side with 5-D), and the demonstrator's success on those.
"""

from __future__ import annotations

import argparse
import os
import time

from benchmarks.record import provenance, write_json  # noqa: E402
import numpy as np  # noqa: E402

from ddpgfd_core.run.demos import collect_demos, episode_seeds, git_commit, make_env  # noqa: E402
from ddpgfd_core.envs.demonstrators import OPEN_GAP, make_demonstrator  # noqa: E402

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
    ("irregular", 5, {"object_scale": 1.0}),
    ("irregular", 4, {"object_scale": 1.0}),
    ("elongated", 5, {}),
    ("elongated", 4, {}),
]


def grasp_widths(task: str, dims: int, episodes: int, seed: int, **kwargs: object) -> np.ndarray:
    """Width (m) across the demonstrator's grasp (``ScriptedDemonstrator.grasp``) of each episode's object, at the
    start of each seed's episode."""
    env = make_env({"task": task, "action_dims": dims, **kwargs})
    demonstrator = make_demonstrator(env)
    widths = []
    for s in episode_seeds(seed, episodes):
        env.reset(seed=int(s))
        widths.append(demonstrator.grasp().width)
    env.close()
    return np.asarray(widths)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=31337)
    parser.add_argument("--out", default=os.path.join("data", "results", "demonstrators.json"))
    parser.add_argument("--tasks", nargs="+", default=None, help="only these tasks (default: every row)")
    args = parser.parse_args()
    commit = git_commit()  # read before the run, while the tree is the one measured
    rows = []
    for task, dims, kwargs in CONFIGS:
        if args.tasks and task not in args.tasks:
            continue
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
        if task in ("irregular", "elongated"):
            wide = grasp_widths(task, dims, args.episodes, args.seed, **kwargs) > OPEN_GAP
            ok = np.asarray([e.success for e in demos.episodes])
            r.update(wider_than_open_fingers=int(wide.sum()), successes_when_wider=int(ok[wide].sum()))
        print(f"{task} {dims}-D {kwargs or ''}: {r['successes']}/{args.episodes} = {r['success_rate']:.3f}", flush=True)
    lines = [f"| task | actions | variant | success (of {args.episodes}) | object wider than the open fingers "
             f"({100 * OPEN_GAP:.0f} cm) across the grasp: episodes, of them successful |", "|---|---|---|---|---|"]
    for r in rows:
        variant = ", ".join(f"{k}={v}" for k, v in r["env_kwargs"].items()) or "default"
        wider = f"{r['wider_than_open_fingers']}, {r['successes_when_wider']}" if "wider_than_open_fingers" in r else "-"
        lines.append(f"| {r['task']} | {r['action_dims']}-D | {variant} | {100 * r['success_rate']:.1f} % | {wider} |")
    table = "\n".join(lines)
    print(table)
    record = provenance("demonstrators.py", commit, seed=args.seed, results=rows, markdown=table)
    write_json(args.out, record)

if __name__ == "__main__":
    main()
