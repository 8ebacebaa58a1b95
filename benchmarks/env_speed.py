"""Control steps per second of the book's Kuka envs, side by side with panda-gym's PandaPickAndPlace-v3.

    python -m benchmarks.env_speed [--steps 3000] [--pixel-steps 600] [--out data/results/env_speed.json]

Both run random actions in one process on one thread, resets included, best of three timings, at comparable
control rates (ours:
10 x 1/240 s = 24 Hz; panda-gym: 20 x 1/500 s = 25 Hz). "With image" means a 64 x 64 RGB observation every step:
ours from its ``obs_mode="pixels"``, panda-gym's from ``render()`` at 64 x 64 (its only way to give an image).
panda-gym is not a dependency of the library: the ``bench`` extra pins it (``pip install -e '.[bench]'``); without
it its rows are left out, with a line saying so. Prints a Markdown table and writes a JSON record with the machine, command and commit.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import ddpgfd_core  # noqa: E402,F401
from benchmarks.record import provenance, write_json  # noqa: E402
from ddpgfd_core.run.runs import git_commit  # noqa: E402
from ddpgfd_core.envs import KUKA_ENV_IDS  # noqa: E402

PANDA_GYM_VERSION = "3.0.7"


def steps_per_second(env: gym.Env, steps: int, seed: int, render: bool = False, repeats: int = 3) -> float:
    """Best of ``repeats`` timings of ``steps`` random-action steps (the best is the least disturbed by other
    processes on the machine)."""
    best = 0.0
    for r in range(repeats):
        env.action_space.seed(seed + r)
        env.reset(seed=seed + r)
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if render:
                env.render()
            if terminated or truncated:
                env.reset()
        best = max(best, steps / (time.perf_counter() - start))
    return best


def have_panda_gym() -> bool:
    """panda-gym is importable; else say how to install it (the ``bench`` extra pins it) and go on without it."""
    try:
        importlib.import_module("panda_gym")
        return True
    except ImportError:
        print(f"panda-gym is not installed, so its rows are left out; install it with pip install -e '.[bench]' "
              f"(panda-gym=={PANDA_GYM_VERSION}).")
        return False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per measurement without images")
    parser.add_argument("--pixel-steps", type=int, default=600, help="steps per measurement with images")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=os.path.join("data", "results", "env_speed.json"))
    args = parser.parse_args()
    commit = git_commit()  # read before the run, while the tree is the one measured

    rows = []
    for task, env_id in KUKA_ENV_IDS.items():
        state = steps_per_second(gym.make(env_id, action_dims=5), args.steps, args.seed)
        pixels = steps_per_second(gym.make(env_id, action_dims=5, obs_mode="pixels", image_size=64), args.pixel_steps, args.seed)
        rows.append({"env": env_id, "control_hz": 24.0, "steps_per_s": state, "steps_per_s_64px": pixels})
        print(f"{env_id}: {state:.0f} steps/s, {pixels:.0f} steps/s with 64x64 images", flush=True)

    panda = None
    if have_panda_gym():
        import panda_gym  # noqa: F401

        state = steps_per_second(gym.make("PandaPickAndPlace-v3"), args.steps, args.seed)
        env = gym.make("PandaPickAndPlace-v3", render_mode="rgb_array", render_width=64, render_height=64)
        pixels = steps_per_second(env, args.pixel_steps, args.seed, render=True)
        panda = {"env": "PandaPickAndPlace-v3", "control_hz": 25.0, "steps_per_s": state, "steps_per_s_64px": pixels}
        print(f"PandaPickAndPlace-v3: {state:.0f} steps/s, {pixels:.0f} steps/s with 64x64 images", flush=True)

    lines = ["| env | control rate | steps/s (state) | steps/s (64x64 image) | ratio to panda-gym (state / image) |",
             "|---|---|---|---|---|"]
    for r in rows + ([panda] if panda else []):
        ratio = (
            f"{r['steps_per_s'] / panda['steps_per_s']:.2f} / {r['steps_per_s_64px'] / panda['steps_per_s_64px']:.2f}"
            if panda
            else "n/a"
        )
        r["ratio_to_panda_state"] = r["steps_per_s"] / panda["steps_per_s"] if panda else None
        r["ratio_to_panda_64px"] = r["steps_per_s_64px"] / panda["steps_per_s_64px"] if panda else None
        lines.append(f"| {r['env']} | {r['control_hz']:.0f} Hz | {r['steps_per_s']:.0f} | {r['steps_per_s_64px']:.0f} | {ratio} |")
    table = "\n".join(lines)
    print(table)

    record = provenance("env_speed.py", commit, seed=args.seed, steps=args.steps, pixel_steps=args.pixel_steps,
                        results=rows + ([panda] if panda else []), markdown=table)
    write_json(args.out, record)

if __name__ == "__main__":
    main()
