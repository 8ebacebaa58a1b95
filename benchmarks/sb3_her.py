"""External reference row: stable-baselines3 TD3 + its own HerReplayBuffer on our Kuka pick-and-place env.

    python -m benchmarks.sb3_her --task pick_and_place --steps 200000 --seed 0

It answers two questions: does the env work with a mainstream RL library (SB3 checks the goal-env convention:
Dict observation, batched ``compute_reward``), and what does a standard HER learner reach on it in the same env-step
budget as our runs (the paper's HER row, without demonstrations, is 0 %)?

Setup. stable-baselines3 is not a dependency of the library: the ``bench`` extra pins it (``pip install -e
'.[bench]'``); without it the script stops with one sentence saying so. The env is wrapped so that
``observation`` is the full state *without* the goal (robot, object poses and velocities, object-gripper offsets):
HER relabels ``desired_goal``, and the goal must not also hide inside another key. TD3 settings follow SB3's and
the HER paper's usual ones for Fetch tasks, scaled to this CPU: 3 x 256 networks, batch 256, lr 1e-3, gamma 0.95,
tau 0.05, Gaussian noise 0.2, buffer 1e6, ``future`` strategy with 4 sampled goals, one gradient step per env step
(twice our agent's 0.5), learning after 1,000 steps. Evaluation: every ``--eval-every`` env steps, 20 episodes of the
deterministic policy on the same evaluation seeds our runs use (``build.evaluation_seeds``).

Writes ``data/results/sb3_td3_her_<task>.csv`` (one row per evaluation) and ``.json`` (command, commit, machine,
settings, final success) and keeps SB3's model in ``runs/sb3_her/`` (git-ignored). Not resumable: a killed run
starts over.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import ddpgfd_core  # noqa: E402,F401  (registers the envs)
from benchmarks.record import provenance, write_json  # noqa: E402
from ddpgfd_core.run.runs import git_commit  # noqa: E402
from ddpgfd_core.envs import KUKA_ENV_IDS  # noqa: E402
from ddpgfd_core.run.build import evaluation_seeds  # noqa: E402

SB3_VERSION = "2.9.2"


class GoalStateObservation(gym.ObservationWrapper):
    """Keeps ``observation`` = state without its goal part, ``achieved_goal`` and ``desired_goal``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.goal_slice = env.unwrapped.state_goal_slice
        state = env.observation_space["state"]
        dim = len(range(*self.goal_slice.indices(state.shape[0])))
        vec = lambda n: gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)  # noqa: E731
        self.observation_space = gym.spaces.Dict({
            "observation": vec(state.shape[0] - dim),
            "achieved_goal": env.observation_space["achieved_goal"],
            "desired_goal": env.observation_space["desired_goal"],
        })

    def observation(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        keep = np.ones(obs["state"].shape[0], bool)
        keep[self.goal_slice] = False
        return {"observation": obs["state"][keep], "achieved_goal": obs["achieved_goal"],
                "desired_goal": obs["desired_goal"]}

    def compute_reward(self, achieved_goal, desired_goal, info):  # what SB3's HER calls through the VecEnv
        return self.env.unwrapped.compute_reward(achieved_goal, desired_goal, info)


def ensure_sb3() -> None:
    """Exit with one sentence when stable-baselines3 is missing (the ``bench`` extra pins it)."""
    try:
        importlib.import_module("stable_baselines3")
    except ImportError:
        raise SystemExit(f"error: this benchmark needs stable-baselines3=={SB3_VERSION}, which is not installed; "
                         f"install it with pip install -e '.[bench]'.") from None


def make_env(task: str) -> gym.Env:
    return GoalStateObservation(gym.make(KUKA_ENV_IDS[task], action_dims=5, obs_mode="state",
                                         disable_env_checker=True))


def evaluate(model, env: gym.Env, episodes: int, seed: int) -> tuple[float, float]:
    """Success rate and mean return of the deterministic policy on our evaluation seeds."""
    successes, returns = [], []
    for episode_seed in evaluation_seeds(seed, episodes):
        obs, info = env.reset(seed=episode_seed)
        done, total = False, 0.0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = terminated or truncated
        successes.append(bool(info["is_success"]))
        returns.append(total)
    return float(np.mean(successes)), float(np.mean(returns))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="pick_and_place", choices=sorted(KUKA_ENV_IDS))
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-every", type=int, default=10_000)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--out", default=os.path.join("data", "results"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    commit = git_commit()
    ensure_sb3()
    from stable_baselines3 import TD3, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_checker import check_env
    from stable_baselines3.common.noise import NormalActionNoise

    env, eval_env = make_env(args.task), make_env(args.task)
    check_env(make_env(args.task), warn=True)  # the goal-env convention, checked by SB3 itself
    settings = dict(batch_size=256, learning_rate=1e-3, gamma=0.95, tau=0.05, buffer_size=1_000_000,
                    learning_starts=1000, train_freq=1, gradient_steps=1, net_arch=[256, 256, 256],
                    noise_sigma=0.2, n_sampled_goal=4, goal_selection_strategy="future")
    model = TD3(
        "MultiInputPolicy", env, seed=args.seed, device="cpu", verbose=0,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        batch_size=256, learning_rate=1e-3, gamma=0.95, tau=0.05, buffer_size=1_000_000, learning_starts=1000,
        train_freq=1, gradient_steps=1, policy_kwargs={"net_arch": [256, 256, 256]},
        action_noise=NormalActionNoise(np.zeros(5), 0.2 * np.ones(5)),
    )
    rows: list[dict] = []
    start = time.perf_counter()

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % args.eval_every == 0:
                success, ret = evaluate(self.model, eval_env, args.eval_episodes, args.seed)
                rows.append({"env_steps": self.num_timesteps, "wall_s": round(time.perf_counter() - start, 1),
                             "success_rate": success, "return_mean": ret})
                print(f"{self.num_timesteps} steps, {rows[-1]['wall_s']:.0f} s: success {success:.2f}", flush=True)
            return True

    model.learn(total_timesteps=args.steps, callback=Evaluate())
    os.makedirs(os.path.join("runs", "sb3_her"), exist_ok=True)
    model.save(os.path.join("runs", "sb3_her", f"td3_her_{args.task}_s{args.seed}"))
    name = f"sb3_td3_her_{args.task}"
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, name + ".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["env_steps", "wall_s", "success_rate", "return_mean"])
        writer.writeheader()
        writer.writerows(rows)
    final = rows[-1] if rows else {}
    table = ["| learner | env steps | final success | best success | wall-clock h |", "|---|---|---|---|---|"]
    if rows:
        table.append(f"| SB3 {SB3_VERSION} TD3 + HerReplayBuffer (future, k=4), no demos | {final['env_steps']} | "
                     f"{100 * final['success_rate']:.0f} % | {100 * max(r['success_rate'] for r in rows):.0f} % | "
                     f"{final['wall_s'] / 3600:.2f} |")
    record = provenance("sb3_her.py", commit, task=args.task, seed=args.seed, steps=args.steps,
                        eval_episodes=args.eval_episodes, sb3=SB3_VERSION, settings=settings,
                        final=final, markdown="\n".join(table))
    write_json(os.path.join(args.out, name + ".json"), record)
    print(table[-1])


if __name__ == "__main__":
    main()
