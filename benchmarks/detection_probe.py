"""The pixel actor's detection head trained before RL, and the weight at which the detection loss matters.

    python -m benchmarks.detection_probe [--task pick_and_place] [--steps 2000] [--seed 0]
        [--out data/results/detection_probe.json]

Builds the ``ours`` pixel run of ``--task`` (20 demos, 64 x 64 images) exactly as training does, then:

1. runs the run's detection pre-training (``Trainer._pretrain_detection``: the encoder and detection head alone on
   the demo frames and 400 fresh scenes of 5 random actions each), and every ``--every`` steps measures the mean error of the
   object, gripper and goal positions on *held-out* frames (demos 20-29 of the demo file, never trained on);
2. measures, on a batch of demo transitions, the gradient norm that each term of the actor loss puts on the
   encoder (the conv layers and the dense layer after them): the policy term ``lambda_q * -Q1``, the BC term
   ``lambda_bc * BC`` and the detection loss with weight 1. Their ratio is the detection weight at which the
   detection loss pulls on the encoder as hard as the rest of the actor loss does.

Writes the error curve (CSV beside the JSON) and the gradient norms; the numbers depend on this machine's load only
in their wall-clock column.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.record import provenance, write_json
from ddpgfd_core.algo import losses as L
from ddpgfd_core.presets import make_config
from ddpgfd_core.run.demos import episode_images, git_commit, load_demos
from ddpgfd_core.algo.replay import DETECTION_KEYS
from ddpgfd_core.run.train import Trainer, default_demo_path


def held_out_frames(task: str, first: int, count: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Images and positions of demo episodes ``first`` .. ``first + count - 1`` of the task's 5-D demo file."""
    demos = load_demos(default_demo_path(task, 5))
    images, targets = [], []
    for i in range(first, first + count):
        images.append(episode_images(demos, i, 64))
        targets.append(np.concatenate([demos.episodes[i].obs[k] for k in DETECTION_KEYS], axis=-1))
    return torch.from_numpy(np.concatenate(images)), torch.from_numpy(np.concatenate(targets).astype(np.float32))


def encoder_gradient_norms(trainer: Trainer) -> dict[str, float]:
    """Gradient norm on the encoder of each actor-loss term, on one demo batch of the run's batch size."""
    agent, cfg = trainer.agent, trainer.config.agent
    batch = trainer.replay.sample(trainer.config.train.batch_size, 0.4, demo_only=True)
    batch = batch._replace(obs=agent.normalize(batch.obs))
    encoder = list(agent.actor.convs.parameters()) + list(agent.actor.image_fc.parameters())
    state = batch.obs["state"]

    def norm(term: torch.Tensor) -> float:
        grads = torch.autograd.grad(term, encoder, allow_unused=True, retain_graph=True)
        return float(torch.sqrt(sum((g.pow(2).sum() for g in grads if g is not None), torch.zeros(()))))

    pi, det = agent.actor(batch.obs)
    q_pi = agent.critic.q1(state, pi)
    q_demo = agent.critic.q1(state, batch.action).detach()
    bc, _ = L.bc_loss(pi, batch.action, is_demo=batch.is_demo, q_demo=q_demo, q_pi=q_pi, q_filter=cfg.q_filter)
    detection, _ = L.detection_loss(det, batch.detection)
    out = {"policy": norm(cfg.lambda_q * -q_pi.mean()), "bc": norm(cfg.lambda_bc * bc),
           "detection_weight_1": norm(detection), "detection_loss": float(detection.detach())}
    out["weight_matching_policy_plus_bc"] = (out["policy"] + out["bc"]) / max(out["detection_weight_1"], 1e-12)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="pick_and_place")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--every", type=int, default=250)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenes", type=int, default=None, help="detection_scenes (default: the config's)")
    ap.add_argument("--scene-steps", type=int, default=None, help="detection_scene_steps (default: the config's)")
    ap.add_argument("--out", default="data/results/detection_probe.json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    commit = git_commit()
    extra = {k: v for k, v in (("detection_scenes", args.scenes), ("detection_scene_steps", args.scene_steps))
             if v is not None}
    cfg = make_config("ours", task=args.task, obs="pixels", steps=1, seed=args.seed, progress=False,
                      detection_pretrain_steps=args.steps, **extra)
    held_images, held_targets = held_out_frames(args.task, 20, 10)

    def held_out_error() -> list[float]:
        with torch.no_grad():
            _, errors = L.detection_loss(trainer.agent.actor.detect(held_images), held_targets)
        return [float(e) for e in errors]

    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg, tmp)
        before = encoder_gradient_norms(trainer)
        rows = [{"detection_updates": 0, "wall_s": 0.0, **dict(zip(("object", "gripper", "target"), held_out_error()))}]
        start = time.perf_counter()
        frames = None
        for upto in range(args.every, args.steps + 1, args.every):
            trainer.config.train.detection_pretrain_steps = upto
            if frames is None:
                t0 = time.perf_counter()
                frames = trainer.detection_frames()
                frame_s = time.perf_counter() - t0
            trainer.detection_frames = lambda: frames  # type: ignore[method-assign]  # render once
            trainer._pretrain_detection(SimpleFlag(), time.perf_counter())
            rows.append({"detection_updates": upto, "wall_s": round(time.perf_counter() - start, 1),
                         **dict(zip(("object", "gripper", "target"), held_out_error()))})
            print(rows[-1], flush=True)
        after = encoder_gradient_norms(trainer)
    csv_path = Path(args.out).with_suffix(".csv")
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    record = provenance("-m benchmarks.detection_probe", commit, seed=args.seed, task=args.task, steps=args.steps,
                        frames=int(len(frames[0])) if frames else 0, render_s=round(frame_s, 1),
                        batch_size=cfg.train.batch_size, detection_lr=cfg.agent.detection_lr,
                        detection_scenes=cfg.train.detection_scenes,
                        detection_scene_steps=cfg.train.detection_scene_steps,
                        held_out="demos 20-29 of the 5-D demo file (never trained on), metres",
                        curve=rows, curve_csv=str(csv_path), encoder_gradient_before=before,
                        encoder_gradient_after=after, lambda_det=cfg.agent.lambda_det)
    lines = ["| detection pre-training steps | wall s | object | gripper | goal |", "|---|---|---|---|---|"]
    lines += [f"| {r['detection_updates']} | {r['wall_s']:.0f} | {100 * r['object']:.1f} cm | "
              f"{100 * r['gripper']:.1f} cm | {100 * r['target']:.1f} cm |" for r in rows]
    lines += ["", f"Gradient norm on the encoder after pre-training, one demo batch: policy term {after['policy']:.2g}, "
              f"BC term {after['bc']:.2g}, detection loss at weight 1 {after['detection_weight_1']:.2g} (at the "
              f"default lambda_det = {cfg.agent.lambda_det:g}: {cfg.agent.lambda_det * after['detection_weight_1']:.2g}); "
              f"{len(frames[0]) if frames else 0} frames ({cfg.train.detection_scenes} scenes x "
              f"{cfg.train.detection_scene_steps + 1} frames + the 20 demos), rendered in {frame_s:.0f} s."]
    record["markdown"] = "\n".join(lines)
    write_json(args.out, record)
    print(record["markdown"])
    print("gradient norms on the encoder, before:", before)
    print("after detection pre-training:", after)


class SimpleFlag:
    """Stands in for the training loop's Ctrl-C flag."""

    stop = False


if __name__ == "__main__":
    main()
