"""Chapter 09 (``notebooks/09_baselines_her_aac_rainbow.ipynb``): the paper's baselines as configurations of one
agent.

Everything here reads ``ddpgfd_core.presets`` itself (``make_config(m)`` for each of ``presets.METHODS``), so the
tables change when a preset changes; the hindsight statistics use the library's own replay buffer
(``replay.PrioritizedReplay`` with ``her_k`` > 0); the PointReach comparison trains the presets with the library's
``Trainer``; the Table 1 rows are read from ``data/results/`` (the stable-baselines3 reference:
``ch09_baselines_her_aac_rainbow_sb3``).
"""

from __future__ import annotations

import inspect
import json
import math
import os
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ddpgfd_core.book.runtime import (POINT_REACH, RESULTS_DIR, ROOT, RunResult, by_size, check_int, entry_finished,
                                      run_config)
from ddpgfd_core.book.checks import FunctionCheck
from ddpgfd_core.book.source import source_of
from ddpgfd_core.book.shipped import read_task_curves, run_commits
from ddpgfd_core.presets import METHODS, RunConfig, make_config

BASELINE_METHODS = ("ddpg", "her", "ours")
"""The three presets the chapter trains on PointReach."""
WIDGET_METHODS = ("ddpg", "her", "ours", "rainbow_ddpg")
"""The presets the widget offers (``aac`` is left out: its preset is a pixel agent)."""
GOAL_RADIUS = 0.1
"""PointReach success radius of the chapter's runs (the env's default; chapter 02 used an easier 0.2)."""


# ------------------------------------------------------------------------------------------------ the presets
def flat_config(config: RunConfig) -> dict[str, Any]:
    """``{"method": ..., "section.field": value, ...}`` of a configuration (tuples as lists, as ``to_dict``)."""
    d = config.to_dict()
    out: dict[str, Any] = {"method": d["method"], "ablations": d["ablations"]}
    for section in ("env", "agent", "replay", "train"):
        out.update({f"{section}.{k}": v for k, v in d[section].items()})
    return out


def config_diff(a: RunConfig, b: RunConfig) -> list[tuple[str, Any, Any]]:
    """Every field in which two configurations differ: ``[(name, value in a, value in b)]``, in field order."""
    fa, fb = flat_config(a), flat_config(b)
    return [(k, fa[k], fb[k]) for k in fa if fa[k] != fb[k]]


def preset_fields(methods: Sequence[str] = METHODS, **overrides: Any) -> list[tuple[str, list[Any]]]:
    """Every field (``"section.field"``) whose value is not the same in all the presets ``methods``, with its value
    in each (``make_config(m, **overrides)``), in field order. ``method`` and ``ablations`` are left out."""
    flats = [flat_config(make_config(m, **overrides)) for m in methods]
    return [(k, [f[k] for f in flats]) for k in flats[0]
            if k not in NAME_FIELDS and len({json.dumps(f[k], sort_keys=True) for f in flats}) > 1]


def _demo_reward(c: RunConfig) -> str:
    return c.replay.demo_reward if c.train.demo_episodes else "- (no demos)"


def _actor_input(c: RunConfig) -> str:
    if c.env.obs == "pixels":
        return {"full_state": "pixels + full state", "robot": "pixels + robot state",
                "robot_goal": "pixels + robot state + goal"}[c.agent.actor_inputs]
    return "full state"


def _bc(c: RunConfig) -> str:
    if c.agent.lambda_bc <= 0 or not c.train.demo_episodes:
        return "off"
    return f"{c.agent.lambda_bc:g}" + (" + Q-filter" if c.agent.q_filter else " (no filter)")


def _per(c: RunConfig) -> str:
    if not c.replay.prioritized:
        return "uniform"
    share = f", demos {c.replay.demo_fraction:g} of a batch" if c.train.demo_episodes else ""
    return f"alpha {c.replay.alpha:g}{share}"


def _n_step(c: RunConfig) -> str:
    return f"1 + {c.replay.n_step}-step (x {c.agent.lambda_n:g})" if c.agent.lambda_n > 0 and c.replay.n_step > 1 \
        else "1-step"


def _detection(c: RunConfig) -> str:
    if c.agent.lambda_det <= 0:
        return "off"
    return f"{c.agent.lambda_det:g}" + ("" if c.env.obs == "pixels" else " (unused: state actor)")


def _resets(c: RunConfig) -> str:
    t = c.train
    if t.demo_reset_start <= 0 and t.demo_reset_end <= 0:
        return "none"
    return f"{t.demo_reset_start:g} -> {t.demo_reset_end:g} over {t.demo_reset_steps:,} steps"


@dataclass(frozen=True)
class Component:
    """One row of the preset matrix: a name, the config fields it reads, and how it shows them."""

    name: str
    fields: tuple[str, ...]
    show: Callable[[RunConfig], str]


COMPONENTS: tuple[Component, ...] = (
    Component("actor input", ("env.obs", "agent.actor_inputs"), _actor_input),
    Component("critics", ("agent.twin_critics",), lambda c: "twin (min of 2)" if c.agent.twin_critics else "one"),
    Component("actor update every", ("agent.policy_delay",),
              lambda c: f"{c.agent.policy_delay} critic step" + ("s" if c.agent.policy_delay > 1 else "")),
    Component("demonstrations", ("train.demo_episodes",), lambda c: str(c.train.demo_episodes or "none")),
    Component("pre-training on demos", ("train.pretrain_steps",),
              lambda c: f"{c.train.pretrain_steps:,} updates" if c.train.pretrain_steps else "none"),
    Component("BC loss (Eq. 6)", ("agent.lambda_bc", "agent.q_filter"), _bc),
    Component("demo reward rule", ("replay.demo_reward",), _demo_reward),
    Component("prioritized replay", ("replay.prioritized", "replay.alpha", "replay.demo_fraction"), _per),
    Component("priority |grad_a Q|^2 weight", ("agent.priority_lambda",), lambda c: f"{c.agent.priority_lambda:g}"),
    Component("returns", ("replay.n_step", "agent.lambda_n"), _n_step),
    Component("HER k (future)", ("replay.her_k",), lambda c: str(c.replay.her_k) if c.replay.her_k else "off"),
    Component("detection loss", ("agent.lambda_det",), _detection),
    Component("demo resets", ("train.demo_reset_start", "train.demo_reset_end", "train.demo_reset_steps"), _resets),
    Component("random actions", ("agent.random_eps",), lambda c: f"{100 * c.agent.random_eps:g} %"),
    Component("updates start after", ("train.learning_starts", "train.demo_episodes"),
              lambda c: "at once (demos)" if c.train.demo_episodes else f"{c.train.learning_starts:,} env steps"),
)
"""The rows of the preset matrix. ``tests/book/test_ch09.py`` checks that every field in which the presets
differ is read by one of them, so a preset that changes a new field shows up as a failing test, not a silent
table."""


def preset_matrix(methods: Sequence[str] = METHODS, **overrides: Any) -> dict[str, Any]:
    """Components x methods: ``{"methods": [...], "rows": [(component, [value per method])]}`` computed from
    ``make_config(m, **overrides)``, plus ``"fields"``: the differing fields no component reads (should be [])."""
    configs = [make_config(m, **overrides) for m in methods]
    rows = [(comp.name, [comp.show(c) for c in configs]) for comp in COMPONENTS]
    read = {f for comp in COMPONENTS for f in comp.fields}
    unread = [name for name, _ in preset_fields(methods, **overrides) if name not in read]
    return {"methods": list(methods), "rows": rows, "fields": unread}


def format_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A plain-text table with aligned columns (what a notebook prints and nbval compares)."""
    text = [[str(h) for h in header]] + [[str(v) for v in r] for r in rows]
    widths = [max(len(r[i]) for r in text) for i in range(len(header))]
    lines = ["  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in text]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def print_preset_matrix(methods: Sequence[str] = METHODS, **overrides: Any) -> dict[str, Any]:
    """Print :func:`preset_matrix` as a table; returns it."""
    m = preset_matrix(methods, **overrides)
    print(format_table(["component", *m["methods"]], [(name, *values) for name, values in m["rows"]]))
    if m["fields"]:
        print("fields that differ between presets but no row shows:", ", ".join(m["fields"]))
    return m


def print_diff(a: RunConfig, b: RunConfig, label_a: str = "", label_b: str = "") -> list[tuple[str, Any, Any]]:
    """Print every field in which ``a`` and ``b`` differ, and how many of the configuration's fields (the name and
    the ablation list aside) were compared; returns the diff."""
    diff = config_diff(a, b)
    label_a, label_b = label_a or a.label, label_b or b.label
    print(format_table(["field", label_a, label_b], diff))
    acting = [k for k, _, _ in diff if k not in NAME_FIELDS]
    n = len(flat_config(a)) - len(NAME_FIELDS)
    print(f"({len(acting)} of {n} configuration fields differ, besides the name)")
    return diff


NAME_FIELDS = ("method", "ablations")
"""The entries of :func:`flat_config` that name a configuration rather than set it."""


# ------------------------------------------------------------------------------------------ Eq. 7 and the labels
def demo_label_conflicts(rules: Sequence[str] = ("all_ones", "env", "sparse_last"), task: str = "pick_and_place",
                         action_dims: int = 5, episodes: int = 20) -> dict[str, dict[str, int]]:
    """How each demo reward rule labels the shipped demos, against the reward the env paid on the same step.

    The demos are those a run of ``task`` loads (``build.load_demo_episodes``: the first ``episodes`` of the
    shipped file, failures dropped). Per rule: ``transitions``, ``one_where_env_zero`` (labelled 1, the env paid
    0) and ``zero_where_env_one`` (labelled 0 although the object was at its goal and the env paid 1)."""
    from ddpgfd_core.run.build import load_demo_episodes
    from ddpgfd_core.algo.replay import relabel_demo_rewards

    demos = load_demo_episodes(make_config("ours", task=task, action_dims=action_dims, demo_episodes=episodes),
                               with_images=False)
    out = {}
    for rule in rules:
        counts = {"demos": len(demos), "transitions": 0, "one_where_env_zero": 0, "zero_where_env_one": 0}
        for e in demos:
            env = np.asarray(e.rewards, np.float32)
            label = relabel_demo_rewards(env, e.success, rule)
            env = env[: len(label)]  # sparse_cut cuts the demo at its first success
            counts["transitions"] += len(label)
            counts["one_where_env_zero"] += int(np.sum((label > 0) & (env == 0)))
            counts["zero_where_env_one"] += int(np.sum((label == 0) & (env > 0)))
        out[rule] = counts
    return out


# ----------------------------------------------------------------------------------------------- AAC and HER
def agents_identical(a: RunConfig, b: RunConfig) -> dict[str, Any]:
    """Build both configurations' agents (``build.make_env`` for the spec, ``Agent(config.agent, spec, seed)``) and
    compare them: the specs, the networks' parameter names and every tensor. Returns ``spec_equal``,
    ``tensors`` (how many were compared) and ``equal`` (all tensors identical)."""
    import torch

    from ddpgfd_core.algo.agent import Agent, AgentSpec
    from ddpgfd_core.run.build import make_env

    built = []
    for c in (a, b):
        env = make_env(c)
        try:
            spec = AgentSpec.for_run(env, c)
        finally:
            env.close()
        agent = Agent(c.agent, spec, c.train.seed)
        tensors = {f"{name}.{k}": v for name in ("actor", "critic")
                   for k, v in getattr(agent, name).state_dict().items()}
        built.append((spec, tensors))
    (spec_a, ta), (spec_b, tb) = built
    equal = ta.keys() == tb.keys() and all(torch.equal(ta[k], tb[k]) for k in ta)
    return {"spec_a": spec_a, "spec_b": spec_b, "spec_equal": spec_a == spec_b, "tensors": len(ta), "equal": equal}


def same_training(a: RunConfig, b: RunConfig) -> dict[str, Any]:
    """Train both configurations (``book.run_config``) and compare every logged number but the clock: returns
    ``identical`` (bool), ``lines`` compared, ``differences`` (the first few) and both results."""
    clock = {"wall_s", "steps_per_s", "updates_per_s", "time"}
    ra, rb = run_config(a), run_config(b)
    la = [{k: v for k, v in m.items() if k not in clock} for m in ra.metrics]
    lb = [{k: v for k, v in m.items() if k not in clock} for m in rb.metrics]
    diffs = [(i, k, x.get(k), y.get(k)) for i, (x, y) in enumerate(zip(la, lb)) for k in sorted(set(x) | set(y))
             if x.get(k) != y.get(k)]
    return {"identical": la == lb and not diffs, "lines": len(la), "differences": diffs[:5], "results": (ra, rb)}


# ------------------------------------------------------------------------------------------------------- HER
def her_code() -> str:
    """The library's HER: ``PrioritizedReplay._her_goals`` whole, and the lines of ``PrioritizedReplay.get`` that
    recompute the rewards and put the new goal into the observations."""
    from ddpgfd_core.algo.replay import PrioritizedReplay

    return "\n".join([
        "# replay.py, PrioritizedReplay._her_goals",
        inspect.getsource(PrioritizedReplay._her_goals).rstrip(),
        "",
        "# replay.py, PrioritizedReplay.get (the HER lines)",
        source_of(PrioritizedReplay.get, "goals = None", "rewards = np.where").text,
        "        ...",
        source_of(PrioritizedReplay.get, "def obs_at", "v[relabel, self.state_goal_slice]").text,
    ])


EPISODE_KEYS = ("state", "achieved_goal", "desired_goal")


def kuka_episodes(policy: str = "random", n: int = 50, seed: int = 0, task: str = "pick_and_place") -> list[Any]:
    """``n`` Kuka episodes (episode i resets with seed ``seed + i``) recorded with ``policy``:

    * ``"random"``: uniformly random actions (``book.random_episodes``);
    * ``"untrained"``: what a fresh ``her`` run stores first: the preset's agent built with ``seed``, untrained,
      acting with its exploration (Gaussian noise 0.2, 30 % random actions), its normalisers updated after each
      episode as the trainer does.
    """
    check_int("n", n, 1)
    if policy == "random":
        from ddpgfd_core.book.figures import random_episodes

        return random_episodes(task, 5, n=n, seed=seed, obs_keys=EPISODE_KEYS)
    if policy != "untrained":
        raise ValueError(f"policy={policy!r} is not allowed; use 'random' or 'untrained'.")
    from ddpgfd_core.algo.agent import Agent, AgentSpec
    from ddpgfd_core.run.build import make_env
    from ddpgfd_core.envs.episode import FunctionPolicy, record_episode

    config = make_config("her", task=task, seed=seed)
    env = make_env(config)
    try:
        agent = Agent(config.agent, AgentSpec.from_env(env, False), seed)
        act = FunctionPolicy(lambda obs: agent.act(obs, explore=True))
        episodes = []
        for i in range(n):
            agent.reset_noise()
            e = record_episode(env, act, seed + i, keys=EPISODE_KEYS, info_keys=())
            agent.observe(e.obs)
            episodes.append(e)
    finally:
        env.close()
    return episodes


def point_reach_episodes(n: int = 50, seed: int = 0, goal_threshold: float = GOAL_RADIUS) -> list[Any]:
    """``n`` PointReach episodes of uniformly random actions (episode i resets with seed ``seed + i``)."""
    from ddpgfd_core.envs.episode import FunctionPolicy, record_episode
    from ddpgfd_core.envs.toy import PointReachEnv

    check_int("n", n, 1)
    env = PointReachEnv(goal_threshold=goal_threshold)
    rng = np.random.default_rng(seed)
    act = FunctionPolicy(lambda obs: rng.uniform(-1.0, 1.0, 2).astype(np.float32))
    return [record_episode(env, act, seed + i, keys=EPISODE_KEYS, info_keys=()) for i in range(n)]


def object_displacement(episodes: Sequence[Any]) -> np.ndarray:
    """Per episode, how far the (first) object got from where it started: max_t ||ag_t - ag_0|| over the first
    three coordinates of ``achieved_goal`` (metres for the Kuka tasks; arena units for PointReach)."""
    return np.array([float(np.max(np.linalg.norm(e.obs["achieved_goal"][:, :3] - e.obs["achieved_goal"][0, :3],
                                                 axis=-1))) for e in episodes])


def hindsight_statistics(episodes: Sequence[Any], task: str = "pick_and_place", her_k: int = 4,
                         samples: int = 4096, seed: int = 0, goal_threshold: float = GOAL_RADIUS) -> dict[str, Any]:
    """Fill the library's replay buffer (``PrioritizedReplay`` with the ``her`` preset's uniform sampling, 1-step
    returns and ``her_k``) with ``episodes`` and sample ``samples`` transitions from it, as training would.

    A sampled row is *relabelled* when its goal (inside ``state``) is not the goal stored with it. Returns the
    share of relabelled rows; among them, the share rewarded, the share whose new goal is where the object already
    was when the episode began (the env's own success test between the episode's first ``achieved_goal`` and the
    goal: a goal reached without moving anything), and the share rewarded *and* at the start; the share rewarded
    among the rows that kept their goal; and the counts. ``goal_threshold`` is PointReach's radius (Kuka: 3 cm,
    fixed by the env).
    """
    from ddpgfd_core.run.build import make_env
    from ddpgfd_core.algo.replay import PrioritizedReplay

    check_int("samples", samples, 1)
    overrides = {"env_kwargs": {"goal_threshold": goal_threshold}} if task == "point_reach" else {}
    config = make_config("her", task=task, her_k=her_k, **overrides)
    env = make_env(config)
    env.close()
    unwrapped = env.unwrapped
    replay = PrioritizedReplay(sum(len(e) + 1 for e in episodes), config.agent.gamma, np.random.default_rng(seed),
                               ("state",), n_step=config.replay.n_step, prioritized=config.replay.prioritized,
                               her_k=her_k, compute_reward=unwrapped.compute_reward,
                               state_goal_slice=unwrapped.state_goal_slice)
    for e in episodes:
        replay.add_episode(e)
    batch = replay.sample(samples)
    d, idx = replay.data, batch.indices
    goal = batch.obs["state"].numpy()[:, unwrapped.state_goal_slice]
    relabelled = np.any(goal != d["desired_goal"][idx], axis=1)
    start = d["achieved_goal"][d["episode_start"][idx]]
    at_start = np.asarray(unwrapped.compute_reward(start, goal, {}), float) > 0
    rewarded = batch.reward.numpy() > 0
    r, k = relabelled, int(relabelled.sum())
    share = lambda x, m: float(x[m].mean()) if m.any() else float("nan")  # noqa: E731
    return {"samples": samples, "relabelled": float(r.mean()), "relabelled_rows": k,
            "rewarded_relabelled": share(rewarded, r), "goal_at_start": share(at_start, r),
            "rewarded_at_start": share(rewarded & at_start, r), "rewarded_kept": share(rewarded, ~r),
            "episodes": len(episodes), "her_k": her_k}


def relabel_future(achieved: np.ndarray, t: int, u: float, threshold: float) -> np.ndarray:
    """HER ``future`` relabelling of one transition (the reference of the chapter's exercise 1).

    ``achieved`` (T+1, G): the achieved goal in each observation s_0 .. s_T of an episode; ``t``: the transition
    (s_t, a_t, s_{t+1}), 0 <= t < T; ``u``: a uniform number in [0, 1). The new goal is the achieved goal of
    observation j = t + 1 + floor(u (T - t)), one of s_{t+1} .. s_T (as ``PrioritizedReplay._her_goals`` draws
    it); the new reward is the sparse reward of reaching it, 1 if ||achieved[t+1] - goal|| < threshold else 0.
    Returns ``np.append(goal, reward)``, shape (G + 1,).
    """
    achieved = np.asarray(achieved, float)
    horizon = achieved.shape[0] - 1
    if not 0 <= t < horizon:
        raise ValueError(f"t={t!r} is not allowed; use 0 <= t < T = {horizon}.")
    j = min(t + 1 + math.floor(u * (horizon - t)), horizon)
    goal = achieved[j]
    reward = float(np.linalg.norm(achieved[t + 1] - goal) < threshold)
    return np.append(goal, reward)


def relabel_episode(achieved: np.ndarray, desired: np.ndarray, u: np.ndarray, threshold: float) -> tuple[np.ndarray,
                                                                                                          np.ndarray]:
    """HER ``future`` relabelling of every transition of one episode (the reference of exercise 3): goals (T, G)
    and rewards (T,). ``achieved`` (T+1, G), ``desired`` (T+1, G): the achieved and desired goals of s_0 .. s_T;
    ``u`` (T,) uniform numbers in [0, 1), one per transition."""
    achieved, u = np.asarray(achieved, float), np.asarray(u, float)
    rows = [relabel_future(achieved, t, float(u[t]), threshold) for t in range(achieved.shape[0] - 1)]
    out = np.stack(rows)
    return out[:, :-1], out[:, -1]


def relabel_episode_checked(achieved: np.ndarray, desired: np.ndarray, u: np.ndarray, threshold: float) -> np.ndarray:
    """:func:`relabel_episode` as one array (T, G + 1), goals then reward, for ``check_function``."""
    goals, rewards = relabel_episode(achieved, desired, u, threshold)
    return np.column_stack([goals, rewards])


def buggy_relabel_episode(achieved: np.ndarray, desired: np.ndarray, u: np.ndarray, threshold: float) -> tuple[
        np.ndarray, np.ndarray]:
    """HER ``future`` relabelling of every transition of one episode: goals (T, G) and rewards (T,).

    ``achieved``, ``desired`` (T+1, G): the achieved and desired goals of s_0 .. s_T; ``u`` (T,) uniform numbers
    in [0, 1), one per transition; ``threshold``: the success radius.
    """
    achieved, desired = np.asarray(achieved, float), np.asarray(desired, float)
    horizon = achieved.shape[0] - 1
    goals, rewards = [], []
    for t in range(horizon):
        j = min(t + 1 + int(np.floor(u[t] * (horizon - t))), horizon)  # a later observation, s_{t+1} .. s_T
        goals.append(achieved[j])
        reached = np.linalg.norm(achieved[t + 1] - desired[t]) < threshold
        rewards.append(float(reached))
    return np.array(goals), np.array(rewards)


def exercise_cases(seed: int = 0) -> dict[str, list[tuple]]:
    """Hidden cases of the chapter's exercises 1 and 3: random walks in 2-D and 3-D (some that never move, as a
    cube nobody touches), transitions at the start, middle and end, ``u`` near 0 and near 1."""
    rng = np.random.default_rng(seed)
    walks = []
    for horizon, dim, step in ((5, 2, 0.3), (8, 3, 0.02), (12, 2, 0.1), (4, 3, 0.0), (20, 3, 0.01)):
        start = rng.uniform(-1, 1, dim)
        walks.append(np.vstack([start, start + np.cumsum(rng.normal(0, step, (horizon, dim)), axis=0)]))
    one = []
    for w in walks:
        horizon = w.shape[0] - 1
        for t in sorted({0, horizon // 2, horizon - 1}):
            for u in (0.0, 0.37, 0.999):
                one.append((w, t, u, 0.05))
    episodes = []
    for w in walks:
        desired = np.repeat(rng.uniform(-1, 1, (1, w.shape[1])), w.shape[0], axis=0)  # one goal per episode
        episodes.append((w, desired, rng.random(w.shape[0] - 1), 0.05))
    return {"one": one, "episode": episodes}


# ------------------------------------------------------------------------------------- PointReach: the presets
def baseline_config(method: str = "her", steps: int | None = None, seed: int = 0,
                    goal_threshold: float = GOAL_RADIUS) -> RunConfig:
    """A preset on PointReach with the book's small networks (``book.POINT_REACH``), the same for every method:
    actor learning rate 1e-3 (as in chapters 02 and 04), updates from 500 env steps (no-demo methods), 10
    scripted demos and ``by_size(100, 500)`` pre-training updates for the methods that use demos. Only the preset
    decides the rest (``make_config(method, ...)``)."""
    steps = steps if steps is not None else by_size(300, 3000)
    check_int("steps", steps, 1)
    if isinstance(goal_threshold, bool) or not isinstance(goal_threshold, (int, float)) or \
            not math.isfinite(goal_threshold) or goal_threshold <= 0:
        raise ValueError(f"goal_threshold={goal_threshold!r} is not allowed; use a positive number.")
    base = make_config(method)
    demos = {"demo_episodes": 10, "pretrain_steps": by_size(100, 500)} if base.train.demo_episodes else {}
    return make_config(method, **{**POINT_REACH, "env_kwargs": {"goal_threshold": float(goal_threshold)}},
                       steps=steps, seed=seed, lr_actor=1e-3, learning_starts=min(500, max(steps // 2, 1)),
                       eval_every=max(steps // 10, 30), **demos)


def train_baselines(methods: Sequence[str] = BASELINE_METHODS, seeds: Sequence[int] = (0, 1, 2),
                    steps: int | None = None, goal_threshold: float = GOAL_RADIUS) -> dict[str, list[RunResult]]:
    """Train each of ``methods`` on PointReach with each seed (:func:`baseline_config`): method -> results."""
    return {m: [run_config(baseline_config(m, steps, s, goal_threshold)) for s in seeds] for m in methods}


def summarize_baselines(results: dict[str, list[RunResult]], threshold: float = 0.9) -> list[dict[str, Any]]:
    """Per method: the final success rate of each seed, their mean, the first env step at which each seed's
    evaluation reached ``threshold`` (None if never), and the training seconds."""
    rows = []
    for method, runs in results.items():
        finals, firsts = [], []
        for r in runs:
            x, y = r.curve("success_rate")
            finals.append(float(y[-1]))
            hit = np.flatnonzero(y >= threshold)
            firsts.append(int(x[hit[0]]) if hit.size else None)
        rows.append({"method": method, "final": finals, "mean": float(np.mean(finals)), "first_at": firsts,
                     "seconds": float(sum(r.seconds for r in runs)), "steps": int(runs[0].config.train.steps)})
    return rows


# --------------------------------------------------------------------------------------- Table 1's zeros, SB3
def zero_rows(path: str | None = None, methods: Sequence[str] = ("her", "ddpg", "aac")) -> list[dict[str, Any]]:
    """The rows of ``methods`` in a ``summary.json`` (default: ``data/results/summary.json``, the sweep before the
    fidelity fixes): task, method, obs, seeds, env steps, each seed's final test and last evaluation, the step
    budget in hours where one cut the run short; and the file's command, commit and date (``"provenance"``).
    Finished entries only (``entry_finished``; a run stopped by its hour budget counts as finished): a row still
    in progress has no final test and is no zero yet.

    Where the file's runs are archived in the repository (its ``root``, as ``data/runs/fidelity``), each row also
    has, for state observations and 5-D actions, ``best_success`` (each seed's best evaluation, from the
    ``curves.csv`` beside the file) and ``commits`` (each seed's run commit, from its ``provenance.json``);
    elsewhere both are None."""
    path = path or os.path.join(RESULTS_DIR, "summary.json")
    if not os.path.isfile(path):
        raise ValueError(f"{path!r} does not exist; `python -m ddpgfd_core sweep --aggregate-only` writes it.")
    with open(path) as f:
        record = json.load(f)
    keep = ("task", "method", "obs", "seeds", "env_steps", "target_steps", "final_test", "final_success",
            "budget_hours")
    archive = os.path.join(ROOT, record["root"]) if record.get("root") else None
    curves_path = os.path.join(os.path.dirname(path), "curves.csv")
    curves = (read_task_curves(curves_path) if archive and os.path.isdir(archive) and os.path.isfile(curves_path)
              else {})  # state observations and 5-D actions, Table 1's rows
    commits = run_commits(path) if curves else {}
    rows = []
    for e in record.get("entries", []):
        if e.get("method") not in methods or not entry_finished(e):
            continue
        row = {k: e.get(k) for k in keep}
        row["best_success"] = row["commits"] = None
        if curves and (e["obs"], e["action_dims"]) == ("state", 5):
            row["best_success"] = [float(curves[(e["task"], e["method"], s)]["success_rate"].max())
                                   if (e["task"], e["method"], s) in curves else None for s in e["seeds"]]
            row["commits"] = commits[(e["task"], e["method"], e["obs"], e["action_dims"])]
        rows.append(row)
    prov = {k: record.get(k) for k in ("command", "commit", "created", "final_test_episodes", "machine")}
    return [{**r, "provenance": prov} for r in rows]


check_relabel_future = FunctionCheck(
    relabel_future, lambda: exercise_cases(seed=0)["one"], "my_relabel",
    doc="Exercise 1: ``my_relabel(achieved, t, u, threshold)`` -> np.append(goal, reward), on hidden walks.",
    hint="j must lie in t+1 .. T (never t itself, never before it); the reward compares the new goal with "
         "achieved[t + 1], where the step led, not with achieved[t].")


check_relabel_episode = FunctionCheck(
    relabel_episode_checked, lambda seed=0: exercise_cases(seed)["episode"], "my_relabel_episode",
    adapt=lambda out: np.column_stack(out),
    doc="Exercise 3: ``fn(achieved, desired, u, threshold) -> (goals, rewards)`` against :func:`relabel_episode` on "
        "hidden cases (``exercise_cases``); prints a hint, never the cases.",
    hint="Both functions draw the same goals; look at what each reward is computed against, "
         "and read the docstring of book.relabel_future.")


__all__ = ["check_relabel_future", "agents_identical", "BASELINE_METHODS", "baseline_config", "buggy_relabel_episode", "check_relabel_episode", "Component", "COMPONENTS", "config_diff", "demo_label_conflicts", "exercise_cases", "flat_config", "format_table", "GOAL_RADIUS", "her_code", "hindsight_statistics", "kuka_episodes", "NAME_FIELDS", "object_displacement", "point_reach_episodes", "preset_fields", "preset_matrix", "print_diff", "print_preset_matrix", "relabel_episode", "relabel_episode_checked", "relabel_future", "same_training", "summarize_baselines", "train_baselines", "WIDGET_METHODS", "zero_rows"]
