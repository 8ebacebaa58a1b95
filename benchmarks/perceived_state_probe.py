"""How well can any actor built on the detection head's positions do? The shipped state policy, steered by them.

    python -m benchmarks.perceived_state_probe [--policy data/checkpoints/pick_and_place_ours_state_wholebuffer_s0.pt]
        [--episodes 50] [--seed 50] [--heads 2000:0 4000:0 4000:200] [--out data/results/perceived_state_probe.json]

A pixel actor has to find in its image what a state actor reads as numbers. This probe asks what that costs before
any pixel run is made:

1. for each of ``--heads`` it trains the pixel actor's encoder and detection head exactly as a pixel run's
   detection pre-training does (``make_config("ours", obs="pixels")``: the demo frames and the fresh scenes), with
   that head's number of updates and of whole scenes of the scripted demonstrator among its frames;
2. with each head it plays ``--episodes`` new episodes (evaluation seed ``--seed``: neither demo nor training nor final-test
   scenes) with the shipped *state* policy four times each, once per variant of what it is told:

   - ``true state``: the state as the env gives it (the policy's own success on these scenes: the ceiling);
   - ``perceived object``: the object's position (and its position relative to the gripper) replaced by the head's
     prediction from the frame, the goal true: what the ``robot_goal`` reading gives a pixel actor;
   - ``perceived goal``: the goal replaced by the head's prediction, the object true;
   - ``perceived object and goal``: both replaced: what the ``robot`` reading leaves to the image.

   The object's orientation and velocities stay true in every variant (no head predicts them), so each perceived
   row is an upper bound for an actor that acts on those positions;
3. on the frames of the ``true state`` episodes it measures the head's held-out errors (cm) of the object, the
   gripper and the goal, split by goals on the table and in the air (probe (b) for the run's own head).

The numbers depend on the machine's physics build only through the episodes (recorded beside them).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from benchmarks.record import provenance, write_json
from ddpgfd_core.run.build import evaluation_seeds
from ddpgfd_core.presets import make_config
from ddpgfd_core.envs.robot import ROBOT_OBS, KukaRobot
from ddpgfd_core.run.evaluation import load_agent
from ddpgfd_core.run.runs import git_commit
from ddpgfd_core.run.train import Trainer

VARIANTS = ("true state", "perceived object", "perceived goal", "perceived object and goal")
TABLE_HEIGHT_CM = 2.0
"""A goal counts as "in the air" when it lies more than this above the lowest goal height of the probe's scenes."""


def trained_head(task: str, action_dims: int, steps: int, seed: int,
                 demonstrator_scenes: int = 0) -> tuple[Any, dict[str, Any]]:
    """The pixel actor after a pixel run's detection pre-training of ``steps`` updates (nothing else trained), with
    ``demonstrator_scenes`` scenes of the scripted demonstrator among its frames, and what that pre-training
    logged."""
    cfg = make_config("ours", task=task, obs="pixels", action_dims=action_dims, seed=seed, steps=1, pretrain_steps=0,
                      detection_pretrain_steps=steps, detection_demonstrator_scenes=demonstrator_scenes,
                      eval_every=10**9, checkpoint_every=10**9, progress=False)
    logged: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(cfg, out, on_log=lambda r: logged.update(r) if r.get("kind") == "detection_pretrain" else None)
        trainer.run(stop_at=0)
        trainer.parts.close()
    return trainer.agent.actor.eval(), logged


def perceived(state: np.ndarray, det: np.ndarray, variant: str, goal_slice: slice) -> np.ndarray:
    """``state`` (34,) of a one-object task with the object's position, its position relative to the TCP and/or the
    goal replaced by the detection head's ``det`` (9,: object, gripper, target), as ``variant`` says."""
    s = state.copy()
    robot = KukaRobot.OBS_DIM  # the robot's 15 numbers come first
    tcp = s[ROBOT_OBS["tcp_pos"]]
    if "object" in variant:
        s[robot:robot + 3] = det[:3]  # the object's state starts with its position
        s[robot + 13:robot + 16] = det[:3] - tcp  # then, after its 13 numbers, its position relative to the TCP
    if "goal" in variant:
        s[goal_slice] = det[6:9]
    return s


def play(policy, head, env: gym.Env, seed: int, variant: str) -> dict[str, Any]:
    """One episode of the state policy told ``variant``; its success and, for every frame, the head's errors."""
    obs, info = env.reset(seed=seed)
    goal_slice = env.unwrapped.state_goal_slice
    errors, success = [], False
    while True:
        with torch.no_grad():
            det = head.detect(torch.as_tensor(obs["image"][None]))[0].numpy()
        true = np.concatenate([info["object_pos"], info["gripper_pos"], info["target_pos"]])
        errors.append([float(np.linalg.norm(det[3 * k:3 * k + 3] - true[3 * k:3 * k + 3])) for k in range(3)])
        action = policy.act({"state": perceived(obs["state"], det, variant, goal_slice)}, explore=False)
        obs, _, terminated, truncated, info = env.step(action)
        success = bool(info["is_success"])
        if terminated or truncated:
            break
    return {"success": success, "errors_m": errors, "goal_z": float(env.unwrapped.task.goal[2])}


def parse_head(text: str) -> tuple[int, int]:
    """``"STEPS:SCENES"`` -> (detection updates >= 1, demonstrator scenes >= 0); anything else is one sentence."""
    try:
        steps, scenes = (int(x) for x in text.split(":"))
    except ValueError:
        steps, scenes = 0, -1
    if steps < 1 or scenes < 0:
        raise SystemExit(f"--heads {text!r} is not allowed; use STEPS:SCENES, e.g. 2000:0 (updates >= 1, "
                         "demonstrator scenes >= 0).")
    return steps, scenes


def held_out_errors(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Mean errors (cm) of the head on the frames of ``rows`` (episodes), all and split by where the goal was."""
    frames = [(e, r["goal_z"]) for r in rows for e in r["errors_m"]]
    errs = np.array([e for e, _ in frames]) * 100.0
    goal_z = np.array([z for _, z in frames])
    air = goal_z > goal_z.min() + TABLE_HEIGHT_CM / 100.0
    names = ("object", "gripper", "goal")
    return {split: {n: float(errs[mask, k].mean()) if mask.any() else None for k, n in enumerate(names)}
            | {"frames": int(mask.sum())}
            for split, mask in (("all", np.ones(len(errs), bool)), ("goal on the table", ~air),
                                ("goal in the air", air))}


def markdown(heads: list[dict[str, Any]], episodes: int) -> str:
    """The README table: one row per head, success of the state policy under each variant, then the errors."""
    lines = ["| head: detection updates, demonstrator scenes | " + " | ".join(f"told {v}" for v in VARIANTS)
             + " | held-out errors (cm): object, gripper, goal | on its last training batches |",
             "|---|" + "---|" * (len(VARIANTS) + 2)]
    for h in heads:
        e, t = h["held_out_errors_cm"]["all"], h["train_errors_cm"]
        lines.append(f"| {h['detection_steps']}, {h['demonstrator_scenes']} | "
                     + " | ".join(f"{100 * h['success_rate'][v]:.0f} % of {episodes}" for v in VARIANTS)
                     + f" | {e['object']:.1f}, {e['gripper']:.1f}, {e['goal']:.1f} | "
                       f"{t['object']:.1f}, {t['gripper']:.1f}, {t['goal']:.1f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="data/checkpoints/pick_and_place_ours_state_wholebuffer_s0.pt",
                        help="a state policy of a one-object task (checkpoint or exported policy)")
    parser.add_argument("--episodes", type=int, default=50, help="new episodes per variant (default 50)")
    parser.add_argument("--seed", type=int, default=50, help="evaluation seed of the episodes (default 50)")
    parser.add_argument("--heads", nargs="+", default=["2000:0", "4000:0", "4000:200"],
                        help="detection heads to probe, each STEPS:SCENES: updates of the detection pre-training and "
                             "scenes of the scripted demonstrator among its frames "
                             "(TrainConfig.detection_demonstrator_scenes); default 2000:0 (a pixel run's) 4000:0 "
                             "4000:200")
    parser.add_argument("--out", default="data/results/perceived_state_probe.json", help="results JSON")
    args = parser.parse_args()
    heads_spec = [parse_head(h) for h in args.heads]
    if args.episodes < 1:
        raise SystemExit(f"--episodes {args.episodes} is not allowed; use at least 1.")
    torch.set_num_threads(1)
    policy, config = load_agent(args.policy)
    if config.env.obs != "state" or config.env.task not in ("pick_and_place", "irregular", "elongated"):
        raise SystemExit(f"{args.policy!r} is a {config.env.obs} policy of {config.env.task}; pass a state policy of a "
                         "one-object task.")
    env = gym.make(config.env.env_id, action_dims=config.env.action_dims, obs_mode="pixels", image_size=64,
                   **config.env.env_kwargs)
    seeds = evaluation_seeds(args.seed, args.episodes)
    heads = []
    for steps, scenes in heads_spec:
        start = time.perf_counter()
        head, logged = trained_head(config.env.task, config.env.action_dims, steps, seed=0,
                                    demonstrator_scenes=scenes)
        head_s = time.perf_counter() - start
        rows: dict[str, list[dict[str, Any]]] = {v: [] for v in VARIANTS}
        for variant in VARIANTS:
            for s in seeds:
                rows[variant].append(play(policy, head, env, s, variant))
            rate = np.mean([r["success"] for r in rows[variant]])
            print(f"head {steps}:{scenes}  {variant:28s} {100 * rate:5.1f} % of {args.episodes} episodes", flush=True)
        held_out = held_out_errors(rows["true state"])
        for split, e in held_out.items():
            print(f"head {steps}:{scenes}  held-out errors, {split:18s} ({e['frames']} frames): " + ", ".join(
                f"{n} {e[n]:.1f} cm" for n in ("object", "gripper", "goal") if e[n] is not None), flush=True)
        heads.append({
            "detection_steps": steps, "demonstrator_scenes": scenes, "detection_pretrain_logged": logged,
            "head_seconds": round(head_s, 1),
            "train_errors_cm": {n: 100.0 * logged[f"det_err_{k}"]
                                for n, k in (("object", "object"), ("gripper", "gripper"), ("goal", "target"))},
            "success_rate": {v: float(np.mean([r["success"] for r in rows[v]])) for v in VARIANTS},
            "successes": {v: [r["success"] for r in rows[v]] for v in VARIANTS},
            "held_out_errors_cm": held_out,
        })
    env.close()
    record = provenance(
        "perceived_state_probe.py", git_commit(), policy=args.policy, task=config.env.task,
        action_dims=config.env.action_dims, episodes=args.episodes, seed=args.seed, eval_seeds=[seeds[0], seeds[-1]],
        heads=heads, air_threshold_cm=TABLE_HEIGHT_CM, markdown=markdown(heads, args.episodes),
    )
    write_json(args.out, record)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
