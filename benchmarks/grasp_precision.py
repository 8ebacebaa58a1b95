"""How precisely must a policy know where the object and the goal are? The scripted demonstrator, misinformed.

    python -m benchmarks.grasp_precision [--episodes 200] [--seed 4242] [--errors-cm 0 1 2 3 4 5]
        [--runs runs/sweep/pick_and_place_ours_pixels_5d_s0 ...] [--out data/results/grasp_precision.json]

The paper's pixel actor sees a 64 x 64 image and the robot's own state, not the object's or the goal's position:
it has to find both in the image. Its detection head (the paper's auxiliary loss) reports how far its estimates
are from the truth (``det_err_object``, ``det_err_target`` in ``metrics.jsonl``: mean Euclidean errors in metres
over a batch). This benchmark asks what such errors cost a controller that is otherwise perfect. The scripted
demonstrator works from a position shifted by ``e`` cm in a uniformly random 3-D direction, drawn once per episode
(a biased estimate, as a feature map that places something a little off would give), either

- ``object``: the grasp point it approaches and closes on (once the fingers have closed it carries and places
  with the true positions), or
- ``goal``: the place it carries the object to (the goal; for stacking, block B under it).

Success is ``info["is_success"]`` at the last step (object within the task's 3 cm of its goal), episode seeds from
``ddpgfd_core.run.demos.episode_seeds(seed, episodes)``, the same seeds for every error.

With ``--runs`` the record also lists, for each run folder named, its last evaluation's success rate and the
detection errors of object, gripper and target logged beside it, so the two can be read side by side.
"""

from __future__ import annotations

import argparse
import os
import time

from benchmarks.record import provenance, write_json  # noqa: E402
import numpy as np  # noqa: E402

from ddpgfd_core.run.demos import episode_seeds, git_commit, make_env, record_episode  # noqa: E402
from ddpgfd_core.envs.demonstrators import ScriptedDemonstrator, Stage  # noqa: E402
from ddpgfd_core.envs.tasks.base import GraspPoint  # noqa: E402
from ddpgfd_core.run.runs import read_evals  # noqa: E402

CONFIGS: list[tuple[str, int]] = [("pick_and_place", 5), ("stack", 5), ("irregular", 5)]


WHAT = ("object", "goal")


class MislocatingDemonstrator(ScriptedDemonstrator):
    """The scripted demonstrator, working from a wrong position of the object (``what="object"``: its grasp point)
    or of the goal (``what="goal"``), ``error`` m off in a random 3-D direction fixed for the episode (``rng`` draws
    it)."""

    def __init__(self, env, what: str, error: float, rng: np.random.Generator) -> None:
        if what not in WHAT:
            raise ValueError(f"what={what!r} is not one of {WHAT}.")
        self.what, self.error, self.rng = what, float(error), rng
        self.offset = np.zeros(3)
        super().__init__(env)

    def reset(self) -> None:
        super().reset()
        direction = self.rng.normal(size=3)
        self.offset = self.error * direction / np.linalg.norm(direction)

    def grasp(self) -> GraspPoint:
        true = super().grasp()
        if self.what != "object" or self.stage not in (Stage.ABOVE, Stage.DESCEND):  # holding it: slip checks
            return true  # use the truth
        return GraspPoint(position=true.position + self.offset, yaw=true.yaw, width=true.width)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        if self.what == "goal":
            obs = {k: v.copy() for k, v in obs.items()}
            if self.stacking:  # the stacking demonstrator aims at block B (achieved_goal[3:6]), not at desired_goal
                obs["achieved_goal"][3:6] += self.offset
            else:
                obs["desired_goal"][:3] += self.offset
        return super().act(obs)


def success_with_error(task: str, dims: int, *, what: str, error: float, episodes: int, seed: int) -> dict:
    """The misinformed demonstrator's successes on ``episodes`` seeded episodes of ``task``."""
    env = make_env({"task": task, "action_dims": dims})
    demonstrator = MislocatingDemonstrator(env, what, error, np.random.default_rng(seed))
    start = time.perf_counter()
    wins = [record_episode(env, demonstrator, s).success for s in episode_seeds(seed, episodes)]
    env.close()
    return {"task": task, "action_dims": dims, "wrong": what, "error_m": error, "episodes": episodes,
            "successes": int(sum(wins)), "success_rate": float(np.mean(wins)), "wall_s": time.perf_counter() - start}


def last_detection(folder: str) -> dict:
    """A run's last evaluation line: env steps, success rate and the logged detection errors (m)."""
    evals = read_evals(folder)
    if not evals:
        raise ValueError(f"{folder} has no evaluation in metrics.jsonl; pass a run folder that has trained.")
    e = evals[-1]
    return {"run": os.path.basename(os.path.normpath(folder)), "env_steps": e["env_steps"],
            "success_rate": e["success_rate"], **{k: e.get(k) for k in
                                                  ("det_err_object", "det_err_gripper", "det_err_target")}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=4242)
    parser.add_argument("--errors-cm", type=float, nargs="+", default=[0, 1, 2, 3, 4, 5])
    parser.add_argument("--runs", nargs="*", default=[], help="run folders whose logged detection errors to list")
    parser.add_argument("--out", default=os.path.join("data", "results", "grasp_precision.json"))
    args = parser.parse_args()
    if any(e < 0 for e in args.errors_cm):
        raise SystemExit(f"--errors-cm must be >= 0, got {args.errors_cm}.")
    commit = git_commit()
    runs = [last_detection(f) for f in args.runs]
    rows = []
    for task, dims in CONFIGS:
        for what in WHAT:
            for e in args.errors_cm:
                rows.append(success_with_error(task, dims, what=what, error=e / 100.0, episodes=args.episodes,
                                                seed=args.seed))
                print(f"{task} {dims}-D {what} off by {e} cm: {rows[-1]['successes']}/{args.episodes}", flush=True)
    header = " | ".join(f"{e:g} cm" for e in args.errors_cm)
    lines = [f"| task | actions | position the demonstrator is given wrong | its success (of {args.episodes}) "
             f"with that position this far off: {header} |", "|---|---|---|" + "---|" * len(args.errors_cm)]
    for task, dims in CONFIGS:
        for what in WHAT:
            cells = [f"{100 * r['success_rate']:.0f} %" for r in rows
                     if r["task"] == task and r["action_dims"] == dims and r["wrong"] == what]
            lines.append(f"| {task} | {dims}-D | {what} | " + " | ".join(cells) + " |")
    if runs:
        lines += ["", "| run | env steps | last evaluation | detection error: object | gripper | target |",
                  "|---|---|---|---|---|---|"]
        for r in runs:
            errs = [("-" if r[k] is None else f"{100 * r[k]:.1f} cm")
                    for k in ("det_err_object", "det_err_gripper", "det_err_target")]
            lines.append(f"| {r['run']} | {r['env_steps']} | {100 * r['success_rate']:.0f} % | " + " | ".join(errs) + " |")
    table = "\n".join(lines)
    print(table)
    write_json(args.out, provenance("grasp_precision.py", commit, seed=args.seed, results=rows, runs=runs,
                                    markdown=table))


if __name__ == "__main__":
    main()
