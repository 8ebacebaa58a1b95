"""Does a learned policy turn the gripper to the object before it closes? Yaw error at the grasp, episode by episode.

    python -m benchmarks.grasp_yaw --runs runs/table1_v3/elongated_ours_state_4d_s1 \\
        data/runs/fidelity/elongated_ours_state_4d_s0 [--policies data/checkpoints/*.pt] [--episodes 100] \\
        [--out data/results/grasp_yaw_elongated.json] [--update]

``--update`` adds runs to an existing file (their checkpoints may be gone from earlier ones): the rows already in it
stay as they were measured, each with the command and commit that measured it, and the file lists what it was
updated from.

A run is a folder with its ``checkpoint.pt``, or an archived run (``data/runs/fidelity``, no checkpoint) whose
policy was shipped: the exported policy among ``--policies`` whose manifest's ``source_sha256`` is the checkpoint
its final test was made with (the actor is the same, so the final test is reproduced exactly, and checked).

Table 2's claim rests on one mechanism: with 5-D actions the gripper can turn until its fingers close across the
object's narrow side (``Task.grasp_point``'s yaw), where a fixed yaw (4-D) often meets a side wider than the open
fingers. This measures whether a trained policy uses that freedom. Each run's last checkpoint plays the same
episodes as its final test (deterministic policy, the seeds of ``results.final_test``); the scripted demonstrator
with the run's action space plays the same seeds as the reference, once per task, action space and seed (runs that
share their final-test episodes share its row, listed under ``for_runs``). Per episode it records, as the object lies
at the start, its extent across the fingers at the 4-D gripper's fixed yaw 0 (``fixed_yaw_width_m``; ``wide``: more
than the open fingers' ``OPEN_GAP``), and, at the first step the fingers are commanded shut with the tool centre
point within ``NEAR_M`` of the object:

- ``yaw_error_rad``: |gripper yaw - grasp yaw| wrapped to [0, pi/2] (a parallel gripper is symmetric under a half
  turn; 0 = fingers across the narrow side, pi/2 = along the long side); None if the fingers never closed near it;
- ``lifted`` (the object rose 2 cm above its start, as in ``failure_modes``) and ``success`` at the end.

The summary splits lifts and successes by whether the yaw error was under ``ALIGNED_RAD`` (about 17 degrees), and
reads the episodes that lifted the object and still failed (the second table): the median of the closest the
object came to its goal, where it ended, how far from its centre the gripper held it while it was up, and how many
were still held up at the end; the goal counts as reached within 3 cm (``envs.tasks.base.goal_reached``). The
third table splits the episodes by ``wide``: where the paper's mechanism says a 4-D learner must fail and a 5-D one
need not.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Collection
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from benchmarks.record import provenance, write_json  # noqa: E402
from ddpgfd_core.book.ch06_pick_and_place_and_stacking import LIFT_M, episode_outcome  # noqa: E402
from ddpgfd_core.envs.demonstrators import OPEN_GAP, make_demonstrator  # noqa: E402
from ddpgfd_core.envs.robot import wrap_half_turn  # noqa: E402
from ddpgfd_core.analysis.results import FINAL_TEST_EPISODES, FINAL_TEST_SEED_OFFSET, final_test  # noqa: E402
from ddpgfd_core.run.runs import CHECKPOINT_NAME, git_commit, has_checkpoint  # noqa: E402
from ddpgfd_core.run.train import evaluation_seeds, load_agent, make_env  # noqa: E402

NEAR_M = 0.04
"""A closing command counts as the grasp when the tool centre point is this close to the object's centre (m)."""
ALIGNED_RAD = 0.3
"""Yaw error under which a grasp counts as aligned with the object's narrow side (rad, about 17 degrees)."""


def yaw_error(gripper_yaw: float, grasp_yaw: float) -> float:
    """|gripper yaw - grasp yaw| for a gripper symmetric under a half turn: in [0, pi/2] (rad)."""
    return float(abs(wrap_half_turn(gripper_yaw - grasp_yaw)))


class _GraspWatch:
    """``book.episode_outcome``'s ``watch``: the yaw error at the first closing command near the object, and where
    the object, the TCP and the goal were before each action."""

    def __init__(self) -> None:
        self.error: float | None = None
        self.fixed_yaw_width: float | None = None  # m across the fingers at yaw 0 as the object lies at the start
        self.was_open = True
        self.object: list[np.ndarray] = []
        self.tcp: list[np.ndarray] = []
        self.goal: list[np.ndarray] = []

    def __call__(self, env: Any, info: dict[str, Any], action: np.ndarray) -> None:
        if self.fixed_yaw_width is None:
            base = env.unwrapped
            self.fixed_yaw_width = float(base.task.grasp_point(base.sim, yaw=0.0).width)
        closing = float(action[-1]) < 0.0
        near = float(np.linalg.norm(info["gripper_pos"] - info["object_pos"])) < NEAR_M
        if self.error is None and closing and self.was_open and near:
            base = env.unwrapped
            self.error = yaw_error(base.robot.gripper_yaw(), base.task.grasp_point(base.sim).yaw)
        self.was_open = not closing
        self.object.append(np.array(info["object_pos"], np.float64))
        self.tcp.append(np.array(info["gripper_pos"], np.float64))
        self.goal.append(np.array(info["target_pos"], np.float64))


def grasp_episode(policy: Any, env: Any, seed: int) -> dict[str, Any]:
    """One deterministic episode from ``reset(seed=seed)`` (``book.episode_outcome``): yaw error at the grasp,
    lifted, success, and what happened after the lift: the closest the object came to its goal
    (``closest_object_goal_m``, over the states actions were chosen in, and the end), where it ended
    (``object_goal_m``), the median TCP-to-object-centre distance while it was ``LIFT_M`` above its start
    (``carry_offset_m``: how far from its centre it is held; None if never up) and whether it was up at the end."""
    watch = _GraspWatch()
    row = episode_outcome(policy, env, seed, watch=watch)
    obj, tcp, goal = np.array(watch.object), np.array(watch.tcp), np.array(watch.goal)
    up = obj[:, 2] > obj[0, 2] + LIFT_M
    closest = min(float(np.linalg.norm(obj - goal, axis=1).min()), row["object_goal_m"])
    return {"seed": int(seed), "yaw_error_rad": watch.error, "fixed_yaw_width_m": watch.fixed_yaw_width,
            "wide": watch.fixed_yaw_width is not None and watch.fixed_yaw_width > OPEN_GAP,
            "lifted": row["lifted"], "success": row["success"],
            "closest_object_goal_m": closest, "object_goal_m": row["object_goal_m"],
            "carry_offset_m": float(np.median(np.linalg.norm((obj - tcp)[up], axis=1))) if up.any() else None,
            "up_at_end": bool(up[-1])}


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts over episodes: grasps attempted, aligned (error < ``ALIGNED_RAD``), and lifts and successes of each;
    lifts and successes over the episodes whose object, as it lay at the start, was wider than the open fingers at
    the 4-D gripper's fixed yaw 0 (``wide``) and over the others (``fits``): the mechanism of Table 2 in one split."""
    tried = [r for r in rows if r["yaw_error_rad"] is not None]
    aligned = [r for r in tried if r["yaw_error_rad"] < ALIGNED_RAD]
    off = [r for r in tried if r["yaw_error_rad"] >= ALIGNED_RAD]

    def part(mine: list[dict[str, Any]]) -> dict[str, int]:
        return {"episodes": len(mine), "lifted": sum(r["lifted"] for r in mine),
                "successes": sum(r["success"] for r in mine)}

    def median(mine: list[dict[str, Any]], key: str) -> float | None:
        values = [r[key] for r in mine if r[key] is not None]
        return float(np.median(values)) if values else None

    errors = [r["yaw_error_rad"] for r in tried]
    lost = [r for r in rows if r["lifted"] and not r["success"]]
    won = [r for r in rows if r["lifted"] and r["success"]]
    return {"episodes": len(rows), "success_rate": float(np.mean([r["success"] for r in rows])),
            "grasped_near": len(tried), "median_yaw_error_rad": float(np.median(errors)) if errors else None,
            "aligned": part(aligned), "not_aligned": part(off),
            "wide": part([r for r in rows if r.get("wide")]), "fits": part([r for r in rows if not r.get("wide")]),
            "lifted_and_lost": {"episodes": len(lost), "median_closest_object_goal_m": median(lost, "closest_object_goal_m"),
                                "median_object_goal_m": median(lost, "object_goal_m"),
                                "median_carry_offset_m": median(lost, "carry_offset_m"),
                                "up_at_end": sum(r["up_at_end"] for r in lost)},
            "lifted_and_won": {"episodes": len(won), "median_carry_offset_m": median(won, "carry_offset_m")}}


def policy_file(folder: Path, policies: list[Path]) -> Path:
    """The checkpoint to measure for run ``folder``: its ``checkpoint.pt``, or for an archived run the shipped
    policy (one of ``policies``) exported from the checkpoint its final test was made with (else one sentence)."""
    if has_checkpoint(folder):
        return folder / CHECKPOINT_NAME
    tested = final_test(folder, 0)  # an archived run: its cached test (the seed is not used for a cache)
    sha = None if tested is None else tested.get("checkpoint_sha256")
    for path in policies:
        manifest = Path(f"{path}.manifest.json")
        if sha is not None and manifest.is_file() and json.loads(manifest.read_text()).get("source_sha256") == sha:
            return path
    raise SystemExit(f"{folder}: no checkpoint.pt, and none of --policies was exported from its tested checkpoint.")


def episodes_key(task: str, action_dims: int, seed: int) -> tuple[str, int, int]:
    """What fixes a run's final-test episodes: its task, action dims and seed."""
    return str(task), int(action_dims), int(seed)


def measure(folder: Path, policies: list[Path], episodes: int,
            scripted_done: Collection[tuple[str, int, int]] = ()) -> list[dict[str, Any]]:
    """The run's policy and the scripted demonstrator (same action space) on the run's final-test seeds; the
    scripted one is left out when the run's ``episodes_key`` is among ``scripted_done`` (its row exists). The
    scripted row's ``run`` names the episodes (task, action space, seed), not the run: runs that share them share
    that row (``main`` measures it once and lists their names under ``for_runs``)."""
    source = policy_file(folder, policies)
    agent, cfg = load_agent(source)
    scripted = episodes_key(cfg.env.task, cfg.env.action_dims, cfg.train.seed) not in scripted_done
    env = make_env(cfg)
    seeds = evaluation_seeds(FINAL_TEST_SEED_OFFSET + cfg.train.seed, episodes)
    players = [("policy", agent)] + ([("scripted", make_demonstrator(env))] if scripted else [])
    try:
        out = []
        for name, policy in players:
            rows = [grasp_episode(policy, env, s) for s in seeds]
            run = folder.name if name == "policy" else scripted_run_name(cfg.env.task, cfg.env.action_dims,
                                                                           cfg.train.seed)
            out.append({"run": run, "who": name, "task": cfg.env.task, "action_dims": cfg.env.action_dims,
                        "seed": cfg.train.seed, "measured": str(source) if name == "policy" else "scripted",
                        **summarize(rows), "per_episode": rows,
                        **({"for_runs": [folder.name]} if name == "scripted" else {})})
    finally:
        env.close()
    return out


def scripted_run_name(task: str, action_dims: int, seed: int) -> str:
    """The ``run`` of a scripted row: the final-test episodes it was measured on, e.g. ``elongated_4d_s0 episodes``."""
    return f"{task}_{action_dims}d_s{seed} episodes"


def _cm(metres: float | None) -> str:
    return "-" if metres is None else f"{100 * metres:.1f} cm"


def _rate(part: dict[str, int], key: str) -> str:
    return "-" if part["episodes"] == 0 else f"{part[key]} of {part['episodes']}"


def kept_rows(path: str, replaced: Collection[str], episodes: int
              ) -> tuple[list[dict[str, Any]], dict[tuple[str, int, int], dict[str, Any]], list[dict[str, Any]]]:
    """What ``--update`` keeps of the file at ``path``: its rows (each stamped with the file's command and commit
    where it has none of its own) except the policy rows of the runs in ``replaced``, its scripted rows by
    ``episodes_key`` (with ``replaced`` taken out of their ``for_runs``, and a row no run still uses dropped), and
    the list of provenance records it was made from (its own first)."""
    with open(path) as f:
        old = json.load(f)
    if old.get("episodes") != episodes:
        raise SystemExit(f"{path!r} was measured on {old.get('episodes')} episodes per run, this run on {episodes}; "
                         "pass the same --episodes or write another --out.")
    stamp = {"commit": old["commit"], "command": old["command"]}
    rows, scripted = [], {}
    for r in old["runs"]:
        r = {**stamp, **r}
        if r["who"] == "policy" and r["run"] in replaced:
            continue
        if r["who"] == "scripted":
            r["for_runs"] = [n for n in r.get("for_runs", []) if n not in replaced]
            if not r["for_runs"]:
                continue
            scripted[episodes_key(r["task"], r["action_dims"], r["seed"])] = r
        rows.append(r)
    earlier = [{k: old[k] for k in ("command", "commit", "created") if k in old}, *old.get("updated_from", [])]
    return rows, scripted, earlier


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", required=True,
                        help="finished run folders (with checkpoint.pt), or archived runs whose policy is shipped")
    parser.add_argument("--policies", nargs="*", default=[], help="exported policies (.pt with a manifest) to "
                        "measure archived runs by")
    parser.add_argument("--episodes", type=int, default=FINAL_TEST_EPISODES)
    parser.add_argument("--out", default=os.path.join("data", "results", "grasp_yaw_elongated.json"))
    parser.add_argument("--update", action="store_true",
                        help="keep the rows of an existing --out file (each keeps the command and commit that measured "
                             "it) and add or replace those of --runs; the scripted rows it holds are reused")
    args = parser.parse_args()
    torch.set_num_threads(1)
    commit = git_commit()
    stamp = {"commit": commit, "command": provenance("grasp_yaw.py", commit)["command"]}  # on each row it measures
    results, scripted_rows = [], {}  # scripted rows by (task, action space, seed): measured once each
    earlier = []  # the provenance of each file this one was updated from
    if args.update and os.path.exists(args.out):
        results, scripted_rows, earlier = kept_rows(args.out, {Path(r).name for r in args.runs}, args.episodes)
    for folder in map(Path, args.runs):
        measured = measure(folder, [Path(p) for p in args.policies], args.episodes, scripted_done=scripted_rows.keys())
        policy = measured[0]
        key = episodes_key(policy["task"], policy["action_dims"], policy["seed"])
        if len(measured) == 1:
            scripted = scripted_rows[key]
            scripted["for_runs"].append(folder.name)
        else:
            scripted = scripted_rows[key] = measured[1]
        cached = final_test(folder, int(policy["seed"]))
        if args.episodes == FINAL_TEST_EPISODES and cached is not None and abs(
                cached["success_rate"] - policy["success_rate"]) > 1e-9:
            raise SystemExit(f"{folder}: these episodes give {policy['success_rate']}, its final test "
                             f"{cached['success_rate']}; they are not the final test's episodes.")
        results += [{**policy, **stamp}] if len(measured) == 1 else [{**policy, **stamp}, {**scripted, **stamp}]
        if len(measured) > 1:
            scripted_rows[key] = results[-1]
        print(folder.name, policy["success_rate"], policy["median_yaw_error_rad"], scripted["success_rate"],
              scripted["median_yaw_error_rad"], flush=True)
    lines = ["| run | who | success | closed the fingers near the object | median yaw error | aligned (< "
             f"{ALIGNED_RAD} rad): lifted | aligned: success | not aligned: lifted | not aligned: success |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        med = "-" if r["median_yaw_error_rad"] is None else f"{np.degrees(r['median_yaw_error_rad']):.0f} deg"
        lines.append(f"| {r['run']} | {r['who']} | {100 * r['success_rate']:.0f} % of {r['episodes']} | "
                     f"{r['grasped_near']} | {med} | {_rate(r['aligned'], 'lifted')} | "
                     f"{_rate(r['aligned'], 'successes')} | {_rate(r['not_aligned'], 'lifted')} | "
                     f"{_rate(r['not_aligned'], 'successes')} |")
    markdown = "\n".join(lines)
    after = ["| run | who | lifted | lifted, success | lifted and lost: closest to goal | ends from goal | held from "
             "its centre | still up at the end | lifted and won: held from its centre |", "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lost, won = r["lifted_and_lost"], r["lifted_and_won"]
        after.append(f"| {r['run']} | {r['who']} | {lost['episodes'] + won['episodes']} | {won['episodes']} | "
                     f"{_cm(lost['median_closest_object_goal_m'])} | {_cm(lost['median_object_goal_m'])} | "
                     f"{_cm(lost['median_carry_offset_m'])} | {lost['up_at_end']} of {lost['episodes']} | "
                     f"{_cm(won['median_carry_offset_m'])} |")
    markdown += ("\n\nAfter the lift: the episodes that lifted the object, and of those that still failed the "
                 "medians of the closest the object came to its goal, where it ended, and how far from its centre it "
                 "was held while up (the goal counts within 3 cm)\n\n" + "\n".join(after))
    split = [f"| run | who | wide at yaw 0: episodes | wide: lifted | wide: success | fits: episodes | fits: lifted | "
             "fits: success |", "|---|---|---|---|---|---|---|---|"]
    for r in results:
        w, f = r["wide"], r["fits"]
        split.append(f"| {r['run']} | {r['who']} | {w['episodes']} | {w['lifted']} | {w['successes']} | "
                     f"{f['episodes']} | {f['lifted']} | {f['successes']} |")
    markdown += (f"\n\nBy the object as it lay at the start: wider than the open fingers ({100 * OPEN_GAP:.0f} cm) "
                 "across the 4-D gripper's fixed yaw 0, or not\n\n" + "\n".join(split))
    print(markdown)
    write_json(args.out, {**provenance("grasp_yaw.py", commit, seeds=sorted({int(r["seed"]) for r in results}),
                                       episodes=args.episodes, near_m=NEAR_M, aligned_rad=ALIGNED_RAD, lift_m=LIFT_M,
                                       open_fingers_m=OPEN_GAP, updated_from=earlier),
                          "runs": results, "markdown": markdown})


if __name__ == "__main__":
    main()
