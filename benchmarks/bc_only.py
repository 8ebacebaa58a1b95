"""Behaviour cloning alone on the shipped demos: how well can the actor imitate the scripted demonstrator?

    python -m benchmarks.bc_only --demos 100 --updates 8000 [--no-normalize] [--seed 0]

Builds the ``ours`` state-mode agent on pick-and-place with ``lambda_q = 0`` (no policy-gradient term) and no
Q-filter, so the actor is trained by the BC loss only, on demo batches (``Agent.pretrain``), and evaluates the
deterministic policy on 20 evaluation episodes every ``updates / 4`` updates. ``--no-normalize`` switches the
running input normaliser off (``normalize_obs=False``), which is how the agent was before it existed. Prints one
line per evaluation; results are not written to ``data/`` (a diagnostic, not a shipped number).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

from ddpgfd_core.presets import make_config  # noqa: E402
from ddpgfd_core.run.train import Trainer, evaluate_agent  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="pick_and_place")
    parser.add_argument("--demos", type=int, default=100)
    parser.add_argument("--updates", type=int, default=8000)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-normalize", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = make_config("ours", task=args.task, obs="state", steps=1000, seed=args.seed, demo_episodes=args.demos,
                      pretrain_steps=100, lambda_q=0.0, q_filter=False, normalize_obs=not args.no_normalize,
                      progress=False)
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(cfg, out)
        start, every, done = time.perf_counter(), max(1, args.updates // 4), 0
        while done < args.updates:
            n = min(every, args.updates - done)
            stats = trainer.agent.pretrain(trainer.replay, n, cfg.train.batch_size, 1.0)
            done += n
            ev = evaluate_agent(trainer.agent, trainer.eval_env, args.episodes, args.seed)
            print(json.dumps({"demos": args.demos, "normalize": not args.no_normalize, "updates": done,
                              "success_rate": ev["success_rate"], "return_mean": ev["return_mean"],
                              "bc_loss": round(stats.get("actor_bc", float("nan")), 4),
                              "seconds": round(time.perf_counter() - start, 1)}), flush=True)


if __name__ == "__main__":
    main()
