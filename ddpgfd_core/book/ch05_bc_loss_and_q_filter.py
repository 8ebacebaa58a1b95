"""Chapter 05 (``notebooks/05_bc_loss_and_q_filter.ipynb``): the behaviour-cloning loss with the Q-filter (Eq. 6).

- showing library code in the page: :func:`source_excerpt` (the page itself uses ``book.show_source``);
- PointReach runs of the 2 x 2 grid BC on/off x Q-filter on/off (:data:`VARIANTS`, :func:`bc_config`,
  :func:`train_bc`, :func:`train_grid`, :func:`plot_grid`), with the scripted demonstrator or a deliberately bad
  one (:func:`bad_demos`: its actions turned by a fixed angle plus Gaussian noise; :func:`demonstrator_score`);
- what the filter keeps and drops over demo states (:func:`q_gap`, :func:`plot_q_gap`);
- behaviour cloning alone on Kuka demos, 20 against 100 (:func:`bc_only_kuka`, :func:`plot_bc_only`; what
  ``benchmarks/bc_only.py`` does, smaller);
- the pass rate over the shipped full runs (:func:`fidelity_q_filter`, :func:`plot_fidelity_q_filter`);
- the exercises' references and cases (:func:`filtered_bc_reference`, :func:`bc_loss_cases`), the suspect of the
  "find the silent bug" exercise (:func:`smooth_q_filter_bc_loss`), and the widget (:func:`bc_widget`).
"""

from __future__ import annotations

import csv
import inspect
import json
import math
import os
import time
from typing import Any, Callable, Sequence

import numpy as np

from ddpgfd_core.book.runtime import (POINT_REACH, RESULTS_DIR, RunResult, by_size, check_int,
                                      entry_finished, entry_progress, run_config)
from ddpgfd_core.presets import RunConfig, make_config

VARIANTS: dict[str, tuple[float, bool]] = {
    "no BC": (0.0, False),
    "BC, no Q-filter": (5.0, False),
    "BC + Q-filter": (5.0, True),
}
"""The cells of the grid that train differently: label -> (lambda_bc, q_filter). The fourth cell, no BC with the
filter on, trains exactly as "no BC" (the filter only gates the BC term); the chapter checks that once."""

BAD_DEMONSTRATOR = {"demo_noise": 0.3, "demo_turn": 60.0}
"""The chapter's bad demonstrator: the scripted action turned by 60 degrees, plus Gaussian noise of std 0.3."""


# ----------------------------------------------------------------------------------------- code in the page
def _excerpt(obj: Any, start: str | None, end: str | None) -> tuple[str, int]:
    """(dedented lines of ``obj``'s source from the first containing ``start`` to the next containing ``end``,
    the file line number of the first)."""
    import textwrap

    lines, line0 = inspect.getsourcelines(obj)
    lines = [l.rstrip("\n") for l in lines]
    first = 0 if start is None else next((i for i, l in enumerate(lines) if start in l), None)
    if first is None:
        raise ValueError(f"start={start!r} is not in the source of {obj.__qualname__}; pick a line that is.")
    last = len(lines) - 1 if end is None else next((i for i in range(first, len(lines)) if end in lines[i]), None)
    if last is None:
        raise ValueError(f"end={end!r} is not in the source of {obj.__qualname__} after {start!r}.")
    return textwrap.dedent("\n".join(lines[first:last + 1])), line0 + first


def source_excerpt(obj: Any, start: str | None = None, end: str | None = None) -> str:
    """The source of ``obj``; with ``start`` / ``end``, only the lines from the first one containing ``start`` to
    the first one after it containing ``end`` (both included), dedented."""
    return _excerpt(obj, start, end)[0]


# ------------------------------------------------------------------------------------------ PointReach runs
def bc_config(lambda_bc: float = 5.0, q_filter: bool = True, steps: int | None = None, seed: int = 0,
              pretrain_steps: int | None = None, demo_episodes: int = 10) -> RunConfig:
    """Chapter 05's run: the paper's agent (``make_config("ours")``, state actor) on PointReach (chapter 02's small
    networks, goal radius 0.2) with ``demo_episodes`` demos, the given BC weight and Q-filter."""
    steps = steps if steps is not None else by_size(300, 4000)
    check_int("steps", steps, 1)
    pretrain_steps = pretrain_steps if pretrain_steps is not None else by_size(50, 200)
    return make_config("ours", **{**POINT_REACH, "eval_episodes": by_size(5, 20)}, steps=steps, seed=seed,
                       lambda_bc=lambda_bc, q_filter=q_filter, demo_episodes=demo_episodes,
                       pretrain_steps=pretrain_steps, lr_actor=1e-3, eval_every=max(steps // 10, 50))


def _check_demonstrator(demo_noise: float, demo_turn: float) -> None:
    for name, value, high in (("demo_noise", demo_noise, 10.0), ("demo_turn", demo_turn, 180.0)):
        low = 0.0 if name == "demo_noise" else -180.0
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or not low <= value <= high:
            raise ValueError(f"{name}={value!r} is not allowed; use a number in [{low:g}, {high:g}].")


def bad_demos(n: int, seed: int, env_kwargs: dict[str, Any] | None = None, *, demo_noise: float = 0.3,
              demo_turn: float = 60.0) -> list[Any]:
    """``n`` PointReach demos (``DemoEpisode``) from episode seeds ``seed, seed+1, ...`` by a bad demonstrator: the
    scripted action (``envs.toy.scripted_action``) turned by ``demo_turn`` degrees, plus Gaussian noise of std
    ``demo_noise`` (from ``numpy.random.default_rng(seed)``), clipped to [-1, 1]. With both 0 these are the
    library's scripted demos (``envs.toy.collect_demos``)."""
    from ddpgfd_core.run.demos import FunctionPolicy, record_episode
    from ddpgfd_core.envs.toy import PointReachEnv, scripted_action

    _check_demonstrator(demo_noise, demo_turn)
    check_int("n", n, 1)
    env = PointReachEnv(**(env_kwargs or {}))
    rng = np.random.default_rng(seed)
    c, s = math.cos(math.radians(demo_turn)), math.sin(math.radians(demo_turn))
    turn = np.array([[c, -s], [s, c]])

    def act(obs: dict[str, np.ndarray]) -> np.ndarray:
        a = scripted_action(obs, env.max_step, env.action_dims).astype(np.float64)
        a[:2] = turn @ a[:2]
        if demo_noise > 0:
            a = a + rng.normal(0.0, demo_noise, a.shape)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    return [record_episode(env, FunctionPolicy(act), seed + i, keys=None, dtype=None) for i in range(n)]


def demonstrator_score(demo_noise: float, demo_turn: float, episodes: int = 100, seed: int = 0,
                       env_kwargs: dict[str, Any] | None = None) -> dict[str, float]:
    """How well the (bad) demonstrator itself does on the evaluation seeds of run ``seed`` (``build.
    evaluation_seeds``): success rate at the last step and mean return (steps within the goal radius)."""
    from ddpgfd_core.run.build import evaluation_seeds

    env_kwargs = env_kwargs if env_kwargs is not None else POINT_REACH["env_kwargs"]
    first = evaluation_seeds(seed, 1)[0]
    demos = bad_demos(episodes, first, env_kwargs, demo_noise=demo_noise, demo_turn=demo_turn)
    return {"success_rate": float(np.mean([d.success for d in demos])),
            "return_mean": float(np.mean([d.rewards.sum() for d in demos])), "episodes": episodes}


def _parts_with_bad_demos(config: RunConfig, demo_noise: float, demo_turn: float) -> Any:
    """The run's parts (``build.build_run``) with the bad demonstrator's demos in the buffer instead of the scripted
    ones: the same demo seeds, failures dropped as ``drop_failed_demos`` says, the normalisers fed with them."""
    import dataclasses

    from ddpgfd_core.run.build import DEMO_SEED_BASE, build_run
    from ddpgfd_core.algo.replay import episode_from_demo

    bare = dataclasses.replace(config, train=dataclasses.replace(
        config.train, demo_episodes=0, pretrain_steps=0, demo_reset_start=0.0, demo_reset_end=0.0))
    parts = build_run(bare)  # the same envs, networks (from the seed) and empty buffer as build_run(config)
    kwargs = {**config.env.make_kwargs(), "obs_mode": "state"}
    kwargs.pop("image_size", None)
    raw = bad_demos(config.train.demo_episodes, DEMO_SEED_BASE, kwargs, demo_noise=demo_noise, demo_turn=demo_turn)
    episodes = [episode_from_demo(d) for d in raw]
    if config.train.drop_failed_demos:
        episodes = [e for e in episodes if e.success]
    if not episodes:
        raise ValueError(f"none of the {len(raw)} demos of demo_noise={demo_noise:g}, demo_turn={demo_turn:g} "
                         f"succeeded; use a better demonstrator or more demo episodes.")
    parts.replay.add_demos(episodes)
    for e in episodes:
        parts.agent.observe(e.obs)
    parts.demos = episodes
    return parts


def train_bc(lambda_bc: float = 5.0, q_filter: bool = True, *, demo_noise: float = 0.0, demo_turn: float = 0.0,
             steps: int | None = None, seed: int = 0, live: Callable[[RunResult], None] | None = None) -> RunResult:
    """Train :func:`bc_config` with the scripted demos (``demo_noise = demo_turn = 0``) or the bad demonstrator's
    (:func:`bad_demos`). ``result.summary["demos_kept"]``: the successful demos that went into the buffer."""
    _check_demonstrator(demo_noise, demo_turn)
    config = bc_config(lambda_bc, q_filter, steps, seed)
    if demo_noise == 0 and demo_turn == 0:
        result = run_config(config, live)
    else:
        result = run_config(config, live, parts=_parts_with_bad_demos(config, demo_noise, demo_turn))
    result.summary["demos_kept"] = len(result.trainer.demos)
    return result


def train_grid(seeds: Sequence[int], demo_noise: float = 0.0, demo_turn: float = 0.0, steps: int | None = None,
               variants: dict[str, tuple[float, bool]] | None = None, progress: bool = True
               ) -> dict[str, list[RunResult]]:
    """:func:`train_bc` for every variant (default :data:`VARIANTS`) and seed: label -> runs, in seed order.
    ``progress`` prints one line per finished run (a class waits a few minutes for the whole grid)."""
    variants = variants or VARIANTS
    out: dict[str, list[RunResult]] = {}
    for label, (bc, qf) in variants.items():
        out[label] = []
        for s in seeds:
            result = train_bc(bc, qf, demo_noise=demo_noise, demo_turn=demo_turn, steps=steps, seed=s)
            out[label].append(result)
            if progress:
                print(f"  {label}, seed {s}: success {run_curve(result, 'success_rate')[1][-1]:.2f} after "
                      f"{result.summary['env_steps']} env steps ({result.seconds:.0f} s)", flush=True)
    return out


def run_curve(result: RunResult, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(env_steps, values) of one metric over the line logged after pre-training (at step 0) and the evaluations."""
    lines = [m for m in result.metrics if m.get("kind") in ("pretrain", "eval")]
    return (np.array([m["env_steps"] for m in lines]), np.array([m.get(key, np.nan) for m in lines], dtype=float))


def grid_table(results: dict[str, list[RunResult]]) -> list[dict[str, Any]]:
    """One row per variant: success after pre-training and at the end, per seed; mean pass rate and BC loss over
    the evaluations after step 0; the demos kept; the seconds of all its runs."""
    rows = []
    for label, runs in results.items():
        rows.append({
            "variant": label,
            "after_pretraining": [run_curve(r, "success_rate")[1][0] for r in runs],
            "final": [run_curve(r, "success_rate")[1][-1] for r in runs],
            "final_return": [run_curve(r, "return_mean")[1][-1] for r in runs],
            "q_filter_pass": float(np.nanmean([np.nanmean(run_curve(r, "q_filter_pass")[1][1:]) for r in runs])),
            "actor_bc": float(np.nanmean([np.nanmean(run_curve(r, "actor_bc")[1][1:]) for r in runs])),
            "demos_kept": [r.summary.get("demos_kept") for r in runs],
            "seconds": sum(r.seconds for r in runs),
        })
    return rows


def print_grid_table(results: dict[str, list[RunResult]]) -> list[dict[str, Any]]:
    """Print :func:`grid_table` (the seeds' values in seed order) and return it."""
    rows = grid_table(results)
    seeds = [r.config.train.seed for r in next(iter(results.values()))]
    print(f"seeds {seeds}; success = share of {next(iter(results.values()))[0].config.train.eval_episodes} "
          f"evaluation episodes ending within the goal radius")
    print(f"{'variant':>16} | {'after pre-training':>18} | {'final success':>17} | {'final return':>18} | "
          f"pass rate | BC loss | seconds")
    for row in rows:
        fmt = lambda v, d=2: "[" + ", ".join(f"{x:.{d}f}" for x in v) + "]"  # noqa: E731
        print(f"{row['variant']:>16} | {fmt(row['after_pretraining']):>18} | {fmt(row['final']):>17} | "
              f"{fmt(row['final_return'], 1):>18} | {row['q_filter_pass']:9.2f} | {row['actor_bc']:7.4f} | "
              f"{row['seconds']:7.0f}")
    return rows


def plot_grid(results: dict[str, list[RunResult]], keys: Sequence[str] = ("success_rate", "actor_bc", "q_filter_pass"),
              reference: dict[str, float] | None = None, title: str = ""):
    """Mean (thick) and single seeds (thin) of each metric per variant against env steps (step 0: after
    pre-training); ``reference`` draws the demonstrator's own success rate as a dotted line."""
    import matplotlib.pyplot as plt

    titles = {"success_rate": "success rate (evaluation)", "actor_bc": "BC loss the actor minimises\n(0 without BC)",
              "q_filter_pass": "Q-filter pass rate: share of demo rows\nwith Q1(s, a_D) > Q1(s, pi(s))",
              "return_mean": "return (steps within the goal radius)"}
    fig, axes = plt.subplots(1, len(keys), figsize=(3.8 * len(keys), 3.1), squeeze=False, dpi=100)
    for ax, key in zip(axes[0], keys):
        for label, runs in results.items():
            curves = [run_curve(r, key) for r in runs]
            x, ys = curves[0][0], np.stack([c[1] for c in curves])
            line, = ax.plot(x, np.nanmean(ys, axis=0), lw=2, label=f"{label} ({len(runs)} seeds)")
            for y in ys:
                ax.plot(x, y, lw=0.6, alpha=0.45, color=line.get_color())
        if reference is not None and key in reference:
            ax.axhline(reference[key], color="k", ls=":", lw=1.2, label="the demonstrator itself")
        ax.set(xlabel="env steps (0 = after pre-training)", title=titles.get(key, key))
        ax.title.set_fontsize(9)
        if key in ("success_rate", "q_filter_pass"):
            ax.set_ylim(-0.03, 1.03)
        if key == "actor_bc":
            ax.set_yscale("symlog", linthresh=1e-3)
    axes[0][0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- what the filter keeps and drops
def q_gap(agent: Any, episodes: Sequence[Any]) -> dict[str, np.ndarray]:
    """Over every demo state s with demo action a_D: ``gap`` = Q1(s, a_D) - Q1(s, pi(s)), ``distance`` =
    ||pi(s) - a_D|| (action units), ``kept`` = gap > 0 (the Q-filter lets BC act there). Inputs normalised as the
    agent normalises them."""
    import torch

    states = np.concatenate([np.asarray(e.obs["state"][:-1], np.float32) for e in episodes])
    actions = np.concatenate([np.asarray(e.actions, np.float32) for e in episodes])
    with torch.no_grad():
        s = agent.normalize({"state": torch.from_numpy(states)})["state"]
        a_d = torch.from_numpy(actions)
        pi = agent.actor({"state": s})[0]
        q = agent.critic.q1(torch.cat([s, s]), torch.cat([a_d, pi]))
    n = len(states)
    gap = (q[:n] - q[n:]).numpy()
    return {"gap": gap, "distance": (pi - a_d).norm(dim=-1).numpy(), "kept": gap > 0}


def plot_q_gap(panels: dict[str, dict[str, np.ndarray]]):
    """One scatter per agent: Q1(s, a_D) - Q1(s, pi(s)) against ||pi(s) - a_D||, kept rows above the zero line."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(3.9 * len(panels), 3.3), squeeze=False, dpi=100)
    for ax, (title, d) in zip(axes[0], panels.items()):
        kept = d["kept"]
        ax.scatter(d["distance"][kept], d["gap"][kept], s=7, alpha=0.6, color="tab:green",
                   label=f"kept: BC acts ({kept.mean():.0%})")
        ax.scatter(d["distance"][~kept], d["gap"][~kept], s=7, alpha=0.6, color="tab:red",
                   label=f"dropped ({(~kept).mean():.0%})")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set(xlabel="||pi(s) - a_D|| (action units)", ylabel="Q1(s, a_D) - Q1(s, pi(s))", title=title)
        ax.title.set_fontsize(9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------------ BC alone on Kuka demos
def bc_only_kuka(demo_path: str, demo_counts: Sequence[int] = (20, 100), updates: int = 2000, chunks: int = 4,
                 eval_episodes: int = 20, held_out: int = 10, seed: int = 0) -> dict[int, list[dict[str, Any]]]:
    """Behaviour cloning alone on the first ``n`` pick-and-place demos of ``demo_path``, for each ``n`` in
    ``demo_counts`` (what ``benchmarks/bc_only.py`` does, smaller): the ``ours`` state agent with ``lambda_q = 0``
    (no policy term) and no Q-filter, trained on demo batches only (``Agent.pretrain``). To fit a class: the actor
    steps at every update (``policy_delay=1``) at ``lr_actor=1e-3``, and the critic, which BC does not use, is
    64-64. After each of ``chunks`` equal chunks of ``updates``: the BC loss mean_j (pi_j(s) - a_D,j)^2 over every
    transition of the training demos and of the ``held_out`` demos after the last ``n`` (never trained on), and the
    success rate on ``eval_episodes`` evaluation episodes. Returns ``n -> rows``."""
    import torch

    from ddpgfd_core.run.build import build_run
    from ddpgfd_core.run.demos import load_demos
    from ddpgfd_core.run.evaluation import evaluate_agent

    for name, value, low in (("updates", updates, 1), ("chunks", chunks, 1), ("eval_episodes", eval_episodes, 1),
                             ("held_out", held_out, 1)):
        check_int(name, value, low)
    episodes = load_demos(demo_path).episodes
    if max(demo_counts) + held_out > len(episodes):
        raise ValueError(f"demo_counts={tuple(demo_counts)} with held_out={held_out} needs "
                         f"{max(demo_counts) + held_out} demos; {demo_path!r} has {len(episodes)}.")
    def rows_of(eps: Sequence[Any]) -> tuple[Any, Any]:
        return (torch.from_numpy(np.concatenate([np.asarray(e.obs["state"][:-1], np.float32) for e in eps])),
                torch.from_numpy(np.concatenate([np.asarray(e.actions, np.float32) for e in eps])))

    def bc_on(agent: Any, states: Any, actions: Any) -> float:
        with torch.no_grad():
            pi = agent.actor(agent.normalize({"state": states}))[0]
        return float((pi - actions).pow(2).mean(dim=-1).mean())

    test_s, test_a = rows_of(episodes[max(demo_counts): max(demo_counts) + held_out])  # after every training set
    out: dict[int, list[dict[str, Any]]] = {}
    for n in demo_counts:
        config = make_config("ours", task="pick_and_place", obs="state", steps=1, seed=seed, demo_episodes=n,
                             demo_path=demo_path, pretrain_steps=updates, lambda_q=0.0, q_filter=False,
                             policy_delay=1, lr_actor=1e-3, critic_hidden=(64, 64), capacity=1000,
                             eval_episodes=eval_episodes, progress=False)
        start = time.perf_counter()
        parts = build_run(config)
        train_s, train_a = rows_of(parts.demos)
        rows, done = [], 0
        try:
            for i in range(chunks):
                k = updates // chunks + (1 if i < updates % chunks else 0)
                parts.agent.pretrain(parts.replay, k, config.train.batch_size, 1.0)
                done += k
                ev = evaluate_agent(parts.agent, parts.eval_env, eval_episodes, seed)
                rows.append({"demos": n, "updates": done, "train_bc": bc_on(parts.agent, train_s, train_a),
                             "held_out_bc": bc_on(parts.agent, test_s, test_a), "success_rate": ev["success_rate"],
                             "return_mean": ev["return_mean"], "seconds": time.perf_counter() - start})
        finally:
            parts.close()
        out[n] = rows
    return out


def plot_bc_only(runs: dict[int, list[dict[str, Any]]]):
    """BC loss on the training demos (solid) and on held-out demos (dashed), and success, against updates."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.1), dpi=100)
    for n, rows in runs.items():
        u = [r["updates"] for r in rows]
        line, = axes[0].plot(u, [r["train_bc"] for r in rows], marker="o", ms=3, label=f"{n} demos: training demos")
        axes[0].plot(u, [r["held_out_bc"] for r in rows], marker="o", ms=3, ls="--", color=line.get_color(),
                     label=f"{n} demos: held-out demos")
        axes[1].plot(u, [r["success_rate"] for r in rows], marker="o", ms=3, color=line.get_color(),
                     label=f"{n} demos")
    axes[0].set(xlabel="BC updates", ylabel="mean_j (pi_j(s) - a_D,j)^2", yscale="log",
                title="BC loss on pick-and-place demos")
    axes[1].set(xlabel="BC updates", ylim=(-0.03, 1.03), title="success of the cloned policy")
    for ax in axes:
        ax.title.set_fontsize(9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------- the shipped full runs
def fidelity_q_filter(folder: str | None = None, task: str = "pick_and_place",
                      methods: Sequence[str] = ("ours", "rainbow_ddpg"), obs: str = "state",
                      action_dims: int = 5) -> dict[str, Any]:
    """The Q-filter pass rate and BC loss of the finished full runs in ``folder`` (default
    ``data/results/fidelity_5e4_buffer/``, the rerun with the fixes and the 5e4-slot buffer): ``rows`` (the
    lines of ``curves.csv`` for ``task``, ``obs``, ``action_dims`` and ``methods``, numbers as floats) and what
    ``summary.json`` says about them (``command``, ``commit``, ``created``, ``machine``, the entries' ``seeds``,
    ``env_steps`` and ``final_success``). Only finished entries (``entry_finished``) count; ``unfinished`` lists
    the ones of ``task`` still in progress (``entry_progress`` lines), whose rows are left out."""
    folder = folder or os.path.join(RESULTS_DIR, "fidelity_5e4_buffer")
    curves, summary = os.path.join(folder, "curves.csv"), os.path.join(folder, "summary.json")
    if not (os.path.isfile(curves) and os.path.isfile(summary)):
        raise ValueError(f"{folder!r} lacks curves.csv or summary.json; they come from "
                         f"python -m ddpgfd_core sweep --aggregate-only --out <run folders> --results {folder}.")
    with open(summary) as f:
        record = json.load(f)
    mine = [e for e in record["entries"] if (e["task"], e["obs"], e["action_dims"]) == (task, obs, action_dims)
            and e["method"] in methods]
    entries = {e["method"]: e for e in mine if entry_finished(e)}
    unfinished = [entry_progress(e) for e in record["entries"] if e["task"] == task and not entry_finished(e)]
    if not entries:
        raise ValueError(f"{summary!r} has no finished entry for task={task!r}, obs={obs!r}, "
                         f"{action_dims}-D actions, methods={list(methods)!r}"
                         + (f" (in progress: {'; '.join(unfinished)})." if unfinished else "."))
    with open(curves, newline="") as f:
        rows = []
        for row in csv.DictReader(f):
            if (row["task"], row["obs"], row["action_dims"]) == (task, obs, str(action_dims)) \
                    and row["method"] in entries:
                rows.append({k: (v if k in ("task", "method", "obs") else float(v) if v != "" else float("nan"))
                             for k, v in row.items()})
    return {"rows": rows, "command": record.get("command"), "commit": record.get("commit"),
            "created": record.get("created"), "machine": record.get("machine"), "unfinished": unfinished,
            "entries": {m: {"seeds": e["seeds"], "env_steps": e["env_steps"], "final_success": e["final_success"]}
                        for m, e in entries.items()}}


def plot_fidelity_q_filter(data: dict[str, Any], keys: Sequence[str] = ("q_filter_pass", "actor_bc")):
    """Each metric of the full runs against env steps: the mean over seeds (thick) and each seed (thin)."""
    import matplotlib.pyplot as plt

    titles = {"q_filter_pass": "Q-filter pass rate over training\n(mean over the updates between evaluations)",
              "actor_bc": "BC loss (mean over the same updates)", "success_rate": "success rate (20 episodes)"}
    rows = data["rows"]
    fig, axes = plt.subplots(1, len(keys), figsize=(4.6 * len(keys), 3.1), squeeze=False, dpi=100)
    for ax, key in zip(axes[0], keys):
        for method in sorted({r["method"] for r in rows}):
            mine = [r for r in rows if r["method"] == method]
            steps = sorted({r["env_steps"] for r in mine})
            mean = [np.nanmean([r[key] for r in mine if r["env_steps"] == t]) for t in steps]
            seeds = sorted({int(r["seed"]) for r in mine})
            line, = ax.plot(steps, mean, lw=2, label=f"{method} ({len(seeds)} seeds)")
            for s in seeds:
                xs = [r for r in mine if int(r["seed"]) == s]
                ax.plot([r["env_steps"] for r in xs], [r[key] for r in xs], lw=0.6, alpha=0.45, color=line.get_color())
        ax.set(xlabel="env steps", title=titles.get(key, key))
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        ax.title.set_fontsize(9)
        if key in ("q_filter_pass", "success_rate"):
            ax.set_ylim(-0.03, 1.03)
        if key == "actor_bc":
            ax.set_yscale("log")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------------------------- the widget
def bc_widget() -> Any:
    """Train chapter 05's run with your BC weight, Q-filter and demonstrator (noise, turn); success, BC loss and
    the Q-filter pass rate are drawn live. Each press adds a curve labelled "run N: <settings that differ>",
    earlier ones stay, faded; "Clear curves" starts a new comparison. Nothing trains until **Train** is pressed
    (``widgets.manual``)."""
    import ipywidgets as W

    from ddpgfd_core.book import widgets

    style = widgets.STYLE
    keys = ("success_rate", "actor_bc", "q_filter_pass")
    controls = dict(
        lambda_bc=W.FloatText(value=5.0, description="BC weight lambda_bc", style=style),
        q_filter=W.Checkbox(value=True, description="Q-filter"),
        demo_noise=W.FloatText(value=0.0, description="demo noise (std)", style=style),
        demo_turn=W.FloatText(value=0.0, description="demo turn (degrees)", style=style),
        steps=W.IntText(value=by_size(300, 4000), description="env steps", style=style),
        seed=W.IntText(value=0, description="seed", style=style),
    )
    history = widgets.RunHistory({name: c.value for name, c in controls.items()})

    def run(lambda_bc: float, q_filter: bool, demo_noise: float, demo_turn: float, steps: int,
            seed: int) -> RunResult:
        settings = dict(lambda_bc=lambda_bc, q_filter=q_filter, demo_noise=demo_noise, demo_turn=demo_turn,
                        steps=steps, seed=seed)
        bc_config(lambda_bc, q_filter, steps, seed)  # checks every value before anything trains
        _check_demonstrator(demo_noise, demo_turn)
        number, result = widgets.train_live(
            lambda live: train_bc(lambda_bc, q_filter, demo_noise=demo_noise, demo_turn=demo_turn, steps=steps,
                                  seed=seed, live=live), keys, "BC + Q-filter on PointReach", history, settings)
        print(widgets.run_line(number, result, history, f"{result.summary['demos_kept']} demos kept; "))
        return result

    return widgets.manual(run, "Train", history, "Clear curves", **controls)


__all__ = ["BAD_DEMONSTRATOR", "bad_demos", "bc_config", "bc_only_kuka", "bc_widget", "run_curve", "demonstrator_score", "fidelity_q_filter", "grid_table", "plot_bc_only", "plot_fidelity_q_filter", "plot_grid", "plot_q_gap", "print_grid_table", "q_gap", "source_excerpt", "train_bc", "train_grid", "VARIANTS"]
