"""Chapter 01 (``notebooks/01_mdp_and_sparse_reward.ipynb``): the corridor's Bellman equation, how often a random
policy ever sees a reward, and the chapter's exercise checkers."""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck


def visits_in_order(positions: np.ndarray, goals: np.ndarray, reward_fn: Callable[..., np.ndarray]) -> np.ndarray:
    """Step at which a trajectory has visited every goal in order, or ``inf``.

    positions (T+1, d), goals (k, d); ``reward_fn(achieved, desired)`` is an env's batched ``compute_reward``.
    Stage j is done at the first step, after stage j-1 was done, at which ``reward_fn`` gives 1 for goal j.
    """
    t = 0
    for g in goals:
        hits = np.flatnonzero(reward_fn(positions[t:], np.broadcast_to(g, positions[t:].shape)) > 0)
        if hits.size == 0:
            return np.inf
        t += int(hits[0])
    return float(t)


def random_walk_stages(stages: Sequence[int] = (1, 2, 3, 4), horizon: int = 400, episodes: int = 500,
                       seed: int = 0) -> dict[str, Any]:
    """PointReach with uniformly random actions: the step at which a k-stage task would first pay a reward.

    A k-stage task here means: visit k goals (drawn uniformly in the arena) in a given order, each within the
    env's own success radius. Every episode is a real PointReach rollout of ``horizon`` random steps; the same
    rollouts are scored for every k. Returns {"stages", "first" (len(stages), episodes) steps or inf, ...}.
    """
    import gymnasium as gym

    env = gym.make("ddpgfd/PointReach-v0", horizon=horizon).unwrapped
    rng = np.random.default_rng(seed)
    first = np.full((len(stages), episodes), np.inf)
    for e in range(episodes):
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
        positions = [obs["achieved_goal"]]
        for _ in range(horizon):
            obs, *_ = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
            positions.append(obs["achieved_goal"])
        positions = np.stack(positions)
        goals = np.concatenate([obs["desired_goal"][None], rng.uniform(-1.0, 1.0, (max(stages) - 1, 2))])
        for i, k in enumerate(stages):
            first[i, e] = visits_in_order(positions, goals[:k], env.compute_reward)
    return {"stages": list(stages), "first": first, "horizon": horizon, "episodes": episodes, "seed": seed,
            "threshold": env.goal_threshold}


KUKA_EVENTS = ("reach: TCP within 3 cm of the cube", "touch: cube moved 1 cm", "lift: cube 3 cm up",
               "goal: reward 1 (Eq. 8)")


def kuka_random_events(horizon: int = 300, episodes: int = 100, seed: int = 0, action_dims: int = 4) -> dict[str, Any]:
    """Pick-and-place with uniformly random actions: the first step of each event of ``KUKA_EVENTS``, or inf.

    The env's own episodes end after 50 steps; here each rollout runs ``horizon`` steps on the unwrapped env
    (stopping early if the cube leaves the table) to see whether a longer horizon would help.
    """
    import gymnasium as gym

    from ddpgfd_core.envs.robot import ROBOT_OBS

    env = gym.make("ddpgfd/KukaPickAndPlace-v0", action_dims=action_dims).unwrapped
    rng = np.random.default_rng(seed)
    first = np.full((len(KUKA_EVENTS), episodes), np.inf)
    try:
        for e in range(episodes):
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
            start = obs["achieved_goal"][:3].copy()
            for t in range(1, horizon + 1):
                obs, reward, _, _, info = env.step(rng.uniform(-1.0, 1.0, action_dims))
                tcp, cube = obs["observation"][ROBOT_OBS["tcp_pos"]], obs["achieved_goal"][:3]
                happened = (np.linalg.norm(tcp - cube) < 0.03, np.linalg.norm(cube - start) > 0.01,
                            cube[2] - env.task.rest_height > 0.03, reward > 0)
                for k, h in enumerate(happened):
                    if h and first[k, e] == np.inf:
                        first[k, e] = t
                if info["object_lost"]:
                    break
    finally:
        env.close()
    return {"events": list(KUKA_EVENTS), "first": first, "horizon": horizon, "episodes": episodes, "seed": seed}


STAGES_DONE = ("none", "above", "descend", "grasp", "lift", "carry")


def kuka_stages_left(random_steps: int = 50, episodes: int = 40, seed: int = 0, action_dims: int = 4) -> dict[str, Any]:
    """Pick-and-place where the scripted demonstrator does the first stages and a random policy the rest.

    For each j in 0..5 the demonstrator acts until it has finished j of its stages (ABOVE, DESCEND, GRASP, LIFT,
    CARRY; j = 5 means until the cube first reaches its goal), then ``random_steps`` uniformly random actions
    follow. Records whether the random part ever earned a reward. Episode i resets with seed ``seed + i``.
    """
    import gymnasium as gym

    from ddpgfd_core.envs.demonstrators import Stage, make_demonstrator

    env = gym.make("ddpgfd/KukaPickAndPlace-v0", action_dims=action_dims).unwrapped
    demonstrator = make_demonstrator(env)
    order = [Stage.ABOVE, Stage.DESCEND, Stage.GRASP, Stage.LIFT, Stage.CARRY]
    rng = np.random.default_rng(seed)
    seen = np.zeros((len(STAGES_DONE), episodes), bool)
    try:
        for j in range(len(STAGES_DONE)):
            for e in range(episodes):
                obs, info = env.reset(seed=seed + e)
                demonstrator.reset()
                for _ in range(200):  # the demonstrator's part
                    if j < len(order) and demonstrator.stage is order[j]:
                        break
                    if j == len(order) and info["is_success"]:
                        break
                    obs, _, _, _, info = env.step(demonstrator.act(obs))
                for _ in range(random_steps):  # the random part
                    obs, reward, _, _, info = env.step(rng.uniform(-1.0, 1.0, action_dims))
                    if reward > 0:
                        seen[j, e] = True
                        break
                    if info["object_lost"]:
                        break
    finally:
        env.close()
    return {"stages_done": list(STAGES_DONE), "seen": seen, "random_steps": random_steps, "episodes": episodes,
            "seed": seed}


def fraction_within(first: np.ndarray, horizons: np.ndarray) -> np.ndarray:
    """For first-event steps (..., E) and horizons (H,): fraction of episodes with the event by each horizon."""
    return (first[..., None, :] <= np.asarray(horizons)[:, None]).mean(axis=-1)


def plot_reward_visibility(walk: dict[str, Any], kuka: dict[str, Any], left: dict[str, Any]):
    """Three panels: PointReach k-stage random walks, Kuka random-policy events, Kuka with stages done for it."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.9))
    h = np.arange(0, walk["horizon"] + 1)
    for k, row in zip(walk["stages"], fraction_within(walk["first"], h)):
        axes[0].plot(h, row, label=f"{k} stage{'s' if k > 1 else ''}")
    axes[0].set(xlabel="horizon T (steps)", ylabel="P(reward seen by step T)", ylim=(-0.02, 1.02),
                title=f"PointReach, random actions\n{walk['episodes']} rollouts, seed {walk['seed']}")
    axes[0].axvline(20, color="0.5", ls=":", lw=1)
    axes[0].legend(fontsize=8)
    h = np.arange(0, kuka["horizon"] + 1)
    for name, row in zip(kuka["events"], fraction_within(kuka["first"], h)):
        axes[1].plot(h, row, label=name)
    axes[1].axvline(50, color="0.5", ls=":", lw=1)
    axes[1].set(xlabel="horizon T (steps)", ylim=(-0.02, 1.02),
                title=f"Kuka pick-and-place, random actions\n{kuka['episodes']} rollouts, seed {kuka['seed']}")
    axes[1].legend(fontsize=8)
    rate = left["seen"].mean(axis=1)
    axes[2].bar(range(len(rate)), rate, color="tab:green")
    axes[2].set_xticks(range(len(rate)), [f"{s}\n({len(rate) - 1 - i} left)" for i, s in enumerate(left["stages_done"])],
                       fontsize=8)
    axes[2].set(ylim=(0, 1.05), xlabel="stages done by the demonstrator",
                title=f"then {left['random_steps']} random steps: P(reward)\n{left['episodes']} episodes each, seed {left['seed']}")
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------------------------- exercises
CORRIDOR_ACTIONS = ("left", "right")


def corridor_q(policy: Sequence[str], gamma: float, k: int) -> np.ndarray:
    """Q_k (3, 2) of the chapter's corridor with ``k`` steps left: row = cell 0-2, column = action (left, right),
    then ``policy[cell]`` in every later step; reward 1 for each step that ends in cell 2 (Eq. 8 in one dimension).
    Q_0 = 0 and Q_k(s, a) = r(s, a) + gamma Q_{k-1}(s', policy[s']) (Eq. 2). The reference of exercise 4."""
    if len(policy) != 3 or any(a not in CORRIDOR_ACTIONS for a in policy):
        raise ValueError(f"policy={policy!r} is not allowed; give one of 'left', 'right' for each of the 3 cells.")
    q = np.zeros((3, 2))
    for _ in range(int(k)):
        new = np.zeros((3, 2))
        for s in range(3):
            for j, a in enumerate(CORRIDOR_ACTIONS):
                nxt = max(0, s - 1) if a == "left" else min(2, s + 1)
                new[s, j] = float(nxt == 2) + gamma * q[nxt, CORRIDOR_ACTIONS.index(policy[nxt])]
        q = new
    return q


def discounted_return(rewards: Sequence[float], gamma: float) -> float:
    """R_0 = sum_i gamma^i r_i (the paper's return from t = 0); the reference for exercise 1."""
    return float(sum(gamma**i * r for i, r in enumerate(rewards)))


def _return_cases() -> list[tuple]:
    rng = np.random.default_rng(1)
    cases = [([0, 0, 1], 0.9), ([], 0.5), ([1.0], 0.0), ([0.5, 0, 2], 0.0)]
    return cases + [(rng.integers(0, 2, int(n)).tolist(), float(g))
                    for n, g in zip(rng.integers(1, 60, 6), rng.uniform(0.5, 1.0, 6))]


check_return = FunctionCheck(
    discounted_return, _return_cases, "my_return",
    doc="Exercise 1: ``fn(rewards, gamma)`` against ``discounted_return`` on hidden cases.",
    hint="R_0 weighs the reward of step i by gamma**i, starting with gamma**0 = 1 for the first "
         "reward; an empty list of rewards has return 0, and gamma = 0 keeps only the first.")


def _corridor_cases() -> list[tuple]:
    return [(("right", "right", "right"), 0.9, 4), (("right", "right", "right"), 0.9, 0),
            (("left", "left", "left"), 0.9, 3), (("right", "left", "right"), 0.5, 5),
            (("left", "right", "left"), 0.98, 7), (("right", "right", "left"), 0.0, 2),
            (("right", "right", "right"), 0.99, 60)]


check_corridor_q = FunctionCheck(
    corridor_q, _corridor_cases, "my_corridor_q",
    doc="Exercise 4: ``fn(policy, gamma, k)`` -> Q_k (3, 2) against :func:`corridor_q` on hidden cases.",
    hint="Start from Q_0 = 0 (a 3 x 2 array of zeros) and apply the one line of Eq. 2 k times; "
         "the value after the first step uses the *policy's* action in the next cell, whatever "
         "action is being valued now, and walls keep the agent inside cells 0-2.")

check_corridor_value = AnswerCheck(
    lambda: corridor_q(("right", "right", "right"), 0.9, 5)[1, CORRIDOR_ACTIONS.index("left")],
    doc="Exercise 2: Q with 5 steps left in cell 1, going left, then always right (gamma = 0.9).",
    hint="write Q_5(1, left) = r(1, left) + gamma x Q_4(cell after going left, right) and read Q_4 from the table's "
         "row for 4 steps left (or list the cells visited and discount each reward).",
    explain="it equals the return of the five steps, read off the rewards of the cells visited.")

__all__ = ["discounted_return", "check_corridor_value", "check_corridor_q", "check_return", "corridor_q", "CORRIDOR_ACTIONS", "fraction_within", "KUKA_EVENTS", "kuka_random_events", "kuka_stages_left",
           "plot_reward_visibility", "random_walk_stages", "STAGES_DONE", "visits_in_order"]
