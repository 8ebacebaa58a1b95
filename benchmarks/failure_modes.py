"""Where a trained pick-and-place policy fails: per-episode grasp, lift and goal distances.

    python benchmarks/failure_modes.py --checkpoint data/checkpoints/pick_and_place_ours_state_s0.pt --episodes 30

Runs the deterministic policy of a checkpoint or exported policy on ``--episodes`` evaluation seeds
(``EVAL_SEED_BASE + 77_000 + i``, apart from the ones ``eval`` uses) and prints, per episode: the goal height, success
at the end, whether the object was lifted 2 cm, the closest the gripper came to the object, and the final and
closest object-goal distances (metres). A diagnostic printed to the terminal, not written to ``data/``.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from ddpgfd_core.train import EVAL_SEED_BASE, load_agent, make_env  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--episodes", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(1)
    agent, cfg = load_agent(args.checkpoint)
    env = make_env(cfg)
    for i in range(args.episodes):
        obs, info = env.reset(seed=EVAL_SEED_BASE + 77_000 + i)
        goal, start = info["target_pos"].copy(), info["object_pos"].copy()
        lifted, closest, dists = False, np.inf, []
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(agent.act(obs, explore=False))
            done = terminated or truncated
            closest = min(closest, float(np.linalg.norm(info["gripper_pos"] - info["object_pos"])))
            lifted |= bool(info["object_pos"][2] > start[2] + 0.02)
            dists.append(float(np.linalg.norm(info["object_pos"] - goal)))
        print(f"episode {i:2d}: goal z {goal[2]:.3f}  success {str(info['is_success']):5s}  lifted {str(lifted):5s}  "
              f"closest gripper-object {closest:.3f}  final object-goal {dists[-1]:.3f}  closest {min(dists):.3f}")


if __name__ == "__main__":
    main()
