"""Where trained policies fail: each run's final test replayed episode by episode, split by stage and goal kind.

    python -m benchmarks.failure_modes --runs runs/sweep/pick_and_place_ours_state_5d_s0 \\
        runs/sweep/pick_and_place_ours_pixels_5d_s0 [--out data/results/failure_modes.json]

For each run folder this replays its final test (the last checkpoint, deterministic policy, the same 100 episode
seeds as ``results.final_test``) and records per episode: where the goal lies (on the table, or 5-20 cm above it
where the object must be held: ``air_goal_prob`` of pick-and-place and irregular objects; stacking's goal is on
block B), whether the object was ever lifted 2 cm above where it started, the closest the gripper (TCP) came to
it, and success at the end. The overall rate is checked against the cached final test (episode seeds and physics
are deterministic, so the two must agree), or the benchmark stops.

Why split by goal kind: a state actor reads the goal as three numbers, while the paper's pixel actor sees only a
marker in one camera image, where a marker in the air and one further away on the table can look alike. Why
lifted: a policy that never picks the object up fails at the first stage of the task, one that lifts it and still
fails, at carrying or placing.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from benchmarks.record import finished_runs, provenance, write_json  # noqa: E402
from ddpgfd_core.run.runs import CHECKPOINT_NAME, git_commit  # noqa: E402
from ddpgfd_core.analysis.results import FINAL_TEST_EPISODES, FINAL_TEST_SEED_OFFSET, final_test  # noqa: E402
from ddpgfd_core.run.train import evaluation_seeds, load_agent, make_env  # noqa: E402
from ddpgfd_core.book.ch06_pick_and_place_and_stacking import LIFT_M as LIFT, episode_outcome  # noqa: E402


def final_test_episode(agent, env, seed: int) -> dict[str, object]:
    """One deterministic-policy episode from ``reset(seed=seed)`` with what the policy got done on the way
    (``book.episode_outcome``, chapter 06, without the per-step rewards)."""
    row = episode_outcome(agent, env, seed)
    del row["rewards"]
    return row


def replay_final_test(folder: Path, episodes: int = FINAL_TEST_EPISODES) -> dict[str, object]:
    """The run's final-test episodes replayed (``final_test_episode`` on each of its seeds), with counts."""
    agent, cfg = load_agent(folder / CHECKPOINT_NAME)
    env = make_env(cfg)
    rows = [final_test_episode(agent, env, s) for s in evaluation_seeds(FINAL_TEST_SEED_OFFSET + cfg.train.seed, episodes)]
    env.close()

    def count(keep) -> dict[str, int]:
        mine = [r for r in rows if keep(r)]
        return {"episodes": len(mine), "successes": sum(r["success"] for r in mine)}

    return {"config": {"task": cfg.env.task, "method": cfg.method, "obs": cfg.env.obs,
                       "action_dims": cfg.env.action_dims, "seed": cfg.train.seed},
            "episodes": episodes, "success_rate": float(np.mean([r["success"] for r in rows])),
            "goal_on_table": count(lambda r: r["goal_on_table"] is True),
            "goal_in_air": count(lambda r: r["goal_on_table"] is False),
            "lifted": count(lambda r: r["lifted"]),
            "median_closest_gripper_object_m": float(np.median([r["closest_gripper_object_m"] for r in rows])),
            "per_episode": rows}


def _rate(part: dict[str, int]) -> str:
    n = part["episodes"]
    return "-" if n == 0 else f"{100 * part['successes'] / n:.0f} % of {n}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", required=True, help="finished run folders (with checkpoint.pt)")
    parser.add_argument("--out", default=os.path.join("data", "results", "failure_modes.json"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    commit = git_commit()
    results = []
    for folder in finished_runs(args.runs):
        row = replay_final_test(folder)
        cached = final_test(folder, int(row["config"]["seed"]))  # type: ignore[index]
        assert cached is not None
        if abs(cached["success_rate"] - row["success_rate"]) > 1e-9:
            raise SystemExit(f"{folder}: the replayed final test gives {row['success_rate']}, the cached one "
                             f"{cached['success_rate']}; the episodes are not the final test's.")
        row.update(run=folder.name, checkpoint_sha256=cached["checkpoint_sha256"])
        results.append(row)
        print(row["run"], row["success_rate"], row["goal_on_table"], row["goal_in_air"], row["lifted"], flush=True)
    lines = [f"| run | final test | goal on the table | goal in the air | object lifted {100 * LIFT:.0f} cm: episodes | "
             "success when lifted | closest gripper-object, median |", "|---|---|---|---|---|---|---|"]
    for r in results:
        lifted = r["lifted"]
        lines.append(f"| {r['run']} | {100 * r['success_rate']:.0f} % of {r['episodes']} | {_rate(r['goal_on_table'])} | "
                     f"{_rate(r['goal_in_air'])} | {lifted['episodes']} of {r['episodes']} | {_rate(lifted)} | "
                     f"{100 * r['median_closest_gripper_object_m']:.1f} cm |")
    markdown = "\n".join(lines)
    print(markdown)
    seeds = sorted({int(r["config"]["seed"]) for r in results})  # type: ignore[index]
    write_json(args.out, {**provenance("failure_modes.py", commit, seeds=seeds, lift_m=LIFT), "runs": results,
                          "markdown": markdown})


if __name__ == "__main__":
    main()
