"""Chapter 06 (``notebooks/06_pick_and_place_and_stacking.ipynb``): the paper's agent on pick-and-place and
stacking, Table 1 and Fig. 3 from the shipped runs.

What the chapter reads: ``data/results/fidelity/`` (the Table 1 rerun with the fidelity fixes and the whole-run
replay buffer: ``summary.json``, ``curves.csv``), ``data/results/fidelity_5e4_buffer/`` (the same with the 5e4-slot
buffer), ``data/results/summary.json`` and ``failure_modes.json`` (older runs, before the fixes), and the two shipped
pick-and-place policies ``data/checkpoints/*_state_wholebuffer_s0.pt``. What it runs: those two policies on the
same fresh episodes (``roll_out_policies``), which gives the failure breakdown (goal on the table or in the air,
object lifted or not: ``episode_outcome``, the logic ``benchmarks/failure_modes.py`` also uses) and a paired
comparison (McNemar's exact test and a paired bootstrap). The widget simulates repeated evaluations of one policy
to show the binomial spread of a 20- against a 100-episode measurement.

A group of runs is *finished* when every seed reached its step budget (``summary.json``'s ``n_finished ==
n_seeds``); unfinished groups are reported apart and never set against finished ones. scipy, torch and the
simulator are imported inside the functions that use them.
"""

from __future__ import annotations

import csv
import json
import os
from collections import defaultdict
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck
from ddpgfd_core.book.runtime import BUFFER_5E4_DIR, FIDELITY_DIR, RESULTS_DIR, ROOT, check_int
from ddpgfd_core.analysis.statistics import mcnemar_exact_p

SHIPPED_DIR = os.path.join(ROOT, "data", "checkpoints")
SHIPPED_FIXED_POLICIES = {
    "ours": os.path.join(SHIPPED_DIR, "pick_and_place_ours_state_wholebuffer_s0.pt"),
    "rainbow_ddpg": os.path.join(SHIPPED_DIR, "pick_and_place_rainbow_ddpg_state_wholebuffer_s0.pt"),
}
"""The two shipped pick-and-place policies of Table 1 (the fidelity fixes and the whole-run replay buffer; seed 0 of
each, 2e5 env steps). The 5e4-buffer rerun's seed-0 policies ship too (``*_state_fixes_s0.pt``, chapter 10)."""
SHIPPED_STACK_POLICY = os.path.join(SHIPPED_DIR, "stack_ours_state_wholebuffer_s0.pt")
"""The shipped stacking policy: ``ours`` of Table 1 (the fidelity fixes and the whole-run buffer), seed 0, 2e5 env
steps. The 5e4-buffer rerun's seed-1 policy ships too (``stack_ours_state_fixes_s1.pt``)."""
LIFT_M = 0.02
"""Metres above its starting height that count as the object lifted (``benchmarks/failure_modes.py`` too)."""
FRESH_EVAL_SEED = 6
"""The chapter's evaluation seed: episodes ``build.evaluation_seeds(6, n)``, none of them a final test's (those
use evaluation seed ``1000 + training seed``) or a periodic evaluation's of these two runs."""
TABLE1_TASK_NAMES = {"pick_and_place": "pick-and-place", "stack": "stacking"}


# ------------------------------------------------------------------------------------------------ Table 1, Fig. 3
@dataclass(frozen=True)
class Table1Row:
    """One (task, method) row of the shipped Table 1 with its status: ``finished`` (every seed reached its step
    budget), ``unfinished`` (some evaluated seed did not) or ``not run``. Rates are fractions; None where absent."""

    task: str
    method: str
    obs: str
    paper: float | None
    status: str
    n_seeds: int
    n_finished: int
    env_steps: tuple[int, ...]
    target_steps: tuple[int, ...]
    last_eval: tuple[float, ...]
    final_test: tuple[float | None, ...]
    eval_mean: float | None
    test_mean: float | None
    test_ci: tuple[float | None, float | None]


def table1_status(path: str | None = None, methods: Sequence[str] = ("ours", "rainbow_ddpg", "aac", "her")
                  ) -> list[Table1Row]:
    """Table 1's rows (5-D actions, state observations where run) read from a ``summary.json``
    (default ``data/results/fidelity/summary.json``), each with the paper's number and its status."""
    from ddpgfd_core.analysis.results import PAPER_TABLE1

    path = path or os.path.join(FIDELITY_DIR, "summary.json")
    if not os.path.isfile(path):
        raise ValueError(f"{path!r} does not exist; table1_status reads a summary.json written by the sweep.")
    with open(path) as f:
        entries = json.load(f)["entries"]
    rows = []
    for task in TABLE1_TASK_NAMES:
        for method in methods:
            found = [e for e in entries if (e["task"], e["method"], e["action_dims"]) == (task, method, 5)]
            found.sort(key=lambda e: e["obs"] != "state")
            paper = PAPER_TABLE1.get((task, method))
            paper = None if paper is None else paper / 100
            if not found:
                rows.append(Table1Row(task, method, "-", paper, "not run", 0, 0, (), (), (), (), None, None,
                                      (None, None)))
                continue
            e = found[0]
            status = "finished" if e["n_finished"] == e["n_seeds"] else "unfinished"
            rows.append(Table1Row(task, method, e["obs"], paper, status, int(e["n_seeds"]), int(e["n_finished"]),
                                  tuple(e["env_steps"]), tuple(e["target_steps"]), tuple(e["final_success"]),
                                  tuple(e["final_test"]), e["mean"], e["test_mean"],
                                  (e["test_ci_low"], e["test_ci_high"])))
    return rows


def table1_lines(rows: Sequence[Table1Row]) -> list[str]:
    """``table1_status``'s rows as printable lines: finished rows with their numbers, the others saying why not."""
    def pct(x: float | None) -> str:
        return "-" if x is None else f"{100 * x:.0f} %"

    lines = []
    for r in rows:
        obs = "" if r.obs in ("state", "-") else f", {r.obs}"
        head = f"{TABLE1_TASK_NAMES[r.task]:>14} {r.method:>12} (paper {pct(r.paper):>4}{obs}): "
        if r.status == "not run":
            lines.append(head + "not run")
        elif r.status == "unfinished":
            steps = ", ".join(f"{s:,} of {t:,}" for s, t in zip(r.env_steps, r.target_steps))
            lines.append(head + f"UNFINISHED ({r.n_finished} of {r.n_seeds} seeds at budget; env steps {steps}); "
                         f"not compared until every seed reaches its budget")
        else:
            tests = ", ".join(pct(t) for t in r.final_test)
            if r.n_seeds == 1:
                lines.append(head + f"final test {pct(r.test_mean)} at 1 seed (no CI); last 20-episode evaluation "
                             f"{pct(r.eval_mean)}")
                continue
            lines.append(head + f"final test {pct(r.test_mean)} [{pct(r.test_ci[0])}, {pct(r.test_ci[1])}] over "
                         f"{r.n_seeds} seeds ({tests}); last 20-episode evaluation {pct(r.eval_mean)}")
    return lines


def peak_and_end(curves: Mapping[tuple[str, str, int], Mapping[str, np.ndarray]],
                 methods: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Per run of ``methods`` (None: every method) in ``curves`` (``read_task_curves``), its best 20-episode
    evaluation and where it came, its mean over the last three evaluations, and the drop from the one to the other
    (points): what the last evaluation alone hides. Sorted by task, method, seed."""
    out = []
    for (task, method, seed), c in sorted(curves.items()):
        if (methods is not None and method not in methods) or len(c["success_rate"]) == 0:
            continue
        best = int(np.argmax(c["success_rate"]))
        end = float(np.mean(c["success_rate"][-3:]))
        out.append({"task": task, "method": method, "seed": seed, "best": float(c["success_rate"][best]),
                    "best_at": int(c["env_steps"][best]), "last3": end, "last_at": int(c["env_steps"][-1]),
                    "drop_points": 100 * (float(c["success_rate"][best]) - end)})
    return out


def buffer_pairs(new: str | None = None, old: str | None = None,
                 methods: Sequence[str] = ("ours", "rainbow_ddpg")) -> list[dict[str, Any]]:
    """The replay buffer's effect, paired by seed: every (task, method, seed) that finished and was final-tested
    in both ``old`` (default the 5e4-buffer rerun's ``summary.json``) and ``new`` (default the whole-run buffer's),
    with both final tests (fractions) and the change in points. The two runs of a pair share task, method, seed and
    every setting but the buffer; they come from different commits (each summary names its own)."""
    def tests(path: str) -> dict[tuple[str, str, int], float]:
        with open(path) as f:
            entries = json.load(f)["entries"]
        return {(e["task"], e["method"], int(s)): float(t) for e in entries
                if e["method"] in methods and e["obs"] == "state" and e["action_dims"] == 5
                for s, t, done in zip(e["seeds"], e.get("final_test") or [], e["finished"])
                if t is not None and done}

    after = tests(new or os.path.join(FIDELITY_DIR, "summary.json"))
    before = tests(old or os.path.join(BUFFER_5E4_DIR, "summary.json"))
    return [{"task": k[0], "method": k[1], "seed": k[2], "buffer_5e4": before[k], "whole_run": after[k],
             "change_points": 100 * (after[k] - before[k])} for k in sorted(set(after) & set(before))]


def buffer_contents(path: str | None = None) -> dict[tuple[str, str, int], dict[str, np.ndarray]]:
    """What the replay buffer's agent region held at each evaluation, per (task, method, seed) of ``curves.csv``
    (default the whole-run buffer's rerun; state, 5-D): ``env_steps``, ``buffer_demo_start`` (share of its
    transitions from episodes that started in a demo state) and ``buffer_span`` (how many env steps back it
    reaches). Runs that did not log them (before commit ``9ae608f``) are left out."""
    path = path or os.path.join(FIDELITY_DIR, "curves.csv")
    runs: dict[tuple[str, str, int], dict[str, list[float]]] = defaultdict(
        lambda: {"env_steps": [], "buffer_demo_start": [], "buffer_span": []})
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["obs"] != "state" or row["action_dims"] != "5" or row.get("buffer_span", "") == "":
                continue
            run = runs[(row["task"], row["method"], int(row["seed"]))]
            for name in run:
                run[name].append(float(row[name]))
    return {k: {name: np.asarray(v) for name, v in run.items()} for k, run in runs.items()}


def plot_buffer_contents(contents: Mapping[tuple[str, str, int], Mapping[str, np.ndarray]],
                         small_capacity: int = 50_000):
    """Two panels over env steps, one line per run: the share of the agent region from demo-state starts, and how
    far back it reaches, beside what a buffer of ``small_capacity`` slots could reach (dashed: about
    ``small_capacity * 50 / 51`` env steps, an episode of 50 steps taking 51 slots)."""
    import matplotlib.pyplot as plt

    colours = {"ours": "C0", "rainbow_ddpg": "C1"}
    fig, (left, right) = plt.subplots(1, 2, figsize=(10.5, 3.4))
    for (task, method, seed), c in sorted(contents.items()):
        style = dict(color=colours.get(method, "0.4"), lw=1.2, ls="-" if task == "pick_and_place" else "--",
                     label=f"{task} {method} s{seed}")
        left.plot(c["env_steps"], c["buffer_demo_start"], **style)
        right.plot(c["env_steps"], c["buffer_span"], **style)
    steps = max((float(c["env_steps"].max()) for c in contents.values()), default=200_000.0)
    reach = small_capacity * 50 / 51
    right.plot([0, reach, steps], [0, reach, reach], color="0.3", ls=":", lw=1.5,
               label=f"a {small_capacity:,}-slot buffer's reach")
    left.set(title="share of the buffer from demo-state starts", xlabel="env steps", ylim=(0, 1))
    right.set(title="env steps the buffer reaches back", xlabel="env steps")
    for ax in (left, right):
        ax.grid(alpha=0.3)
        ax.xaxis.set_major_formatter(lambda x, _: f"{x / 1000:.0f}k")
    right.yaxis.set_major_formatter(lambda x, _: f"{x / 1000:.0f}k")
    right.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def plot_table1_curves(curves: Mapping[tuple[str, str, int], Mapping[str, np.ndarray]], rows: Sequence[Table1Row],
                       source: str = "data/results/fidelity/curves.csv"):
    """Fig. 3 from the shipped runs: one panel per task, every seed thin, the mean of the seeds thick (over the steps
    all of them reached), the paper's Table 1 number dotted in the method's colour (always for ours and
    rainbow_ddpg, for the other methods where they were run); unfinished groups dashed and labelled so."""
    import matplotlib.pyplot as plt

    colours = {"ours": "C0", "rainbow_ddpg": "C1", "aac": "C2", "her": "C3"}
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 3.6), sharey=True)
    for ax, task in zip(axes, TABLE1_TASK_NAMES):
        for r in (r for r in rows if r.task == task):
            c = colours.get(r.method, "0.3")
            if r.paper is not None and (r.status != "not run" or r.method in ("ours", "rainbow_ddpg")):
                ax.axhline(r.paper, color=c, ls=":", lw=1.3)
                ax.text(1.0, r.paper, f" paper {100 * r.paper:.0f} %", color=c, fontsize=8, va="center",
                        transform=ax.get_yaxis_transform())
            seeds = sorted(s for (t, m, s) in curves if (t, m) == (task, r.method))
            if not seeds:
                continue
            ls = "-" if r.status == "finished" else "--"
            for s in seeds:
                run = curves[(task, r.method, s)]
                ax.plot(run["env_steps"], run["success_rate"], color=c, lw=0.7, alpha=0.35, ls=ls)
            n = min(len(curves[(task, r.method, s)]["env_steps"]) for s in seeds)
            x = curves[(task, r.method, seeds[0])]["env_steps"][:n]
            y = np.mean([curves[(task, r.method, s)]["success_rate"][:n] for s in seeds], axis=0)
            label = f"{r.method}, {len(seeds)} seed{'s' if len(seeds) > 1 else ''}" + \
                ("" if r.status == "finished" else f", UNFINISHED ({max(r.env_steps):,} of {max(r.target_steps):,} steps)")
            ax.plot(x, y, color=c, lw=2.2, ls=ls, label=label, marker="o" if n == 1 else None)
        budget = max((max(r.target_steps) for r in rows if r.task == task and r.target_steps), default=200_000)
        ax.set(title=f"{TABLE1_TASK_NAMES[task]} (state, 5-D actions)", xlabel="env steps", ylim=(-0.03, 1.03),
               xlim=(0, 1.02 * budget))
        ax.xaxis.set_major_formatter(lambda x, _: f"{x / 1000:.0f}k")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7.5, loc="upper left")
        else:
            ax.text(0.5, 0.5, "no evaluated run yet", transform=ax.transAxes, ha="center", color="0.4")
    axes[0].set_ylabel("success rate (20-episode evaluations)")
    fig.suptitle(f"Fig. 3 from the shipped runs ({source}); dotted: the paper's Table 1",
                 fontsize=10)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------------------------ rolling out
def episode_outcome(agent: Any, env: Any, seed: int,
                    watch: Callable[[Any, dict[str, Any], np.ndarray], None] | None = None) -> dict[str, Any]:
    """One deterministic-policy episode from ``reset(seed=seed)`` (the same steps as ``evaluation.run_episode``),
    with what the policy got done: success at the end, where the goal lies (``goal_on_table``: True / False for
    pick-and-place, None for stacking, whose goal is on block B), whether the object rose ``LIFT_M`` above its start,
    the closest the gripper came to it (m), how far it ended from its goal (``object_goal_m``), and every step's
    reward.

    ``agent`` has ``act(obs, explore)`` (an agent, an exported policy, or a scripted demonstrator) and ``reset()``,
    called after the env's reset, if it has one. ``watch(env, info, action)``, if given, sees each action before
    the env takes it, with the ``info`` of the state it was chosen in (``benchmarks/grasp_yaw`` reads the grasp)."""
    obs, info = env.reset(seed=seed)
    if hasattr(agent, "reset"):
        agent.reset()
    start_z, lifted, closest, rewards, done = float(info["object_pos"][2]), False, np.inf, [], False
    while not done:
        action = agent.act(obs, explore=False)
        if watch is not None:
            watch(env, info, action)
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(float(reward))
        closest = min(closest, float(np.linalg.norm(info["gripper_pos"] - info["object_pos"])))
        lifted |= bool(info["object_pos"][2] > start_z + LIFT_M)
        done = terminated or truncated
    task = env.unwrapped.task
    on_table = bool(task.goal_on_table) if hasattr(task, "air_goal_prob") else None
    return {"seed": int(seed), "success": bool(info["is_success"]), "goal_on_table": on_table, "lifted": lifted,
            "closest_gripper_object_m": closest,
            "object_goal_m": float(np.linalg.norm(info["object_pos"] - info["target_pos"])), "rewards": rewards}


def roll_out_policies(paths: Mapping[str, str] | None = None, episodes: int = 20, eval_seed: int = FRESH_EVAL_SEED
                      ) -> dict[str, list[dict[str, Any]]]:
    """Each policy (name -> checkpoint or exported policy file; default the two shipped fixed policies) on the same
    ``episodes`` episodes ``build.evaluation_seeds(eval_seed, episodes)``: name -> one ``episode_outcome`` each."""
    from ddpgfd_core.run.build import evaluation_seeds, make_env
    from ddpgfd_core.run.evaluation import load_agent

    check_int("episodes", episodes, 1)
    check_int("eval_seed", eval_seed, 0)
    paths = dict(SHIPPED_FIXED_POLICIES if paths is None else paths)
    out = {}
    for name, path in paths.items():
        agent, config = load_agent(path)
        env = make_env(config)
        try:
            out[name] = [episode_outcome(agent, env, s) for s in evaluation_seeds(eval_seed, episodes)]
        finally:
            env.close()
    return out


def outcome_breakdown(outcomes: Sequence[Mapping[str, Any]]) -> dict[str, tuple[int, int]]:
    """(successes, episodes) overall, by goal kind and by lifting: keys ``all``, ``goal on the table``,
    ``goal in the air``, ``lifted``, ``never lifted``."""
    parts = {"all": lambda o: True, "goal on the table": lambda o: o["goal_on_table"] is True,
             "goal in the air": lambda o: o["goal_on_table"] is False, "lifted": lambda o: o["lifted"],
             "never lifted": lambda o: not o["lifted"]}
    return {name: (sum(bool(o["success"]) for o in outcomes if keep(o)), sum(1 for o in outcomes if keep(o)))
            for name, keep in parts.items()}


def where_lost(outcomes: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """The lost episodes sorted by stage: never lifted (failed at reaching or grasping), lifted and lost with the
    goal in the air, lifted and lost with the goal on the table."""
    lost = [o for o in outcomes if not o["success"]]
    return {"never lifted": sum(not o["lifted"] for o in lost),
            "lifted, goal in the air": sum(o["lifted"] and o["goal_on_table"] is False for o in lost),
            "lifted, goal on the table": sum(o["lifted"] and o["goal_on_table"] is True for o in lost),
            "lost in all": len(lost)}


def read_failure_modes(path: str | None = None) -> list[dict[str, Any]]:
    """A file written by ``benchmarks/failure_modes.py`` (default ``data/results/failure_modes.json``: ours and
    rainbow_ddpg from before the fidelity fixes; ``failure_modes_baselines.json`` holds the her and ddpg reruns; 100
    final-test episodes each): one row per run with its counts, ``where_lost`` from its
    stored episodes, and the median over episodes of the closest the gripper came to the object (m)."""
    path = path or os.path.join(RESULTS_DIR, "failure_modes.json")
    with open(path) as f:
        data = json.load(f)
    return [{"run": r["run"], "success_rate": r["success_rate"], "breakdown": outcome_breakdown(r["per_episode"]),
             "where_lost": where_lost(r["per_episode"]), "median_closest_m": r["median_closest_gripper_object_m"],
             "commit": data["commit"], "created": data["created"]}
            for r in data["runs"]]


def plot_breakdown(outcomes_by_policy: Mapping[str, Sequence[Mapping[str, Any]]]):
    """Success rate of each policy overall, by goal kind and by lifting, with the episode count on each bar."""
    import matplotlib.pyplot as plt

    names = list(outcomes_by_policy)
    parts = ["all", "goal on the table", "goal in the air", "lifted", "never lifted"]
    fig, ax = plt.subplots(figsize=(8.4, 3.0))
    width = 0.8 / len(names)
    for i, name in enumerate(names):
        b = outcome_breakdown(outcomes_by_policy[name])
        x = np.arange(len(parts)) + (i - (len(names) - 1) / 2) * width
        rates = [b[p][0] / b[p][1] if b[p][1] else 0.0 for p in parts]
        ax.bar(x, rates, width=width, color=f"C{i}", label=name)
        for xi, p, rate in zip(x, parts, rates):
            ax.text(xi, rate + 0.02, f"{b[p][0]}/{b[p][1]}", ha="center", fontsize=7)
    ax.set_xticks(np.arange(len(parts)), parts)
    ax.set(ylabel="success rate", ylim=(0, 1.15))
    ax.set_title("where the shipped policies succeed (successes / episodes on each bar)", fontsize=10)
    ax.legend(fontsize=8, loc="upper right", ncol=len(names))
    fig.tight_layout()
    return fig


def outcome_strip(policy_path: str, seed: int, steps: int = 6, size: tuple[int, int] = (200, 150)):
    """``steps`` evenly spaced pictures of one episode of the policy (``figures.policy_episode``), titled with the
    step and whether the object is at its goal. Returns (figure, episode)."""
    from ddpgfd_core.book.figures import frame_strip, policy_episode

    check_int("steps", steps, 2)
    episode = policy_episode(policy_path, seed, size)
    picks = np.unique(np.linspace(0, len(episode), steps).round().astype(int))
    labels = [f"step {t}" + (" (at goal)" if t and episode.rewards[t - 1] > 0 else "") for t in picks]
    verdict = "success" if episode.success else "failure"
    fig = frame_strip([episode.frames[t] for t in picks], labels, per_row=len(picks), width=1.75,
                      title=f"{episode.config.method}, reset(seed={seed}): {verdict}")
    return fig, episode


# ------------------------------------------------------------------------------------------------ counting success
def success_rate_at_end(rewards_per_episode: Sequence[Sequence[float]]) -> float:
    """The env's success: the object is at its goal *after the last step* (the last step's reward is 1; an episode
    that ended early because the object left the table ends with reward 0)."""
    if not len(rewards_per_episode):
        raise ValueError("success_rate_at_end needs at least one episode.")
    return float(np.mean([len(r) > 0 and r[-1] > 0 for r in rewards_per_episode]))


def success_rate_any_step(rewards_per_episode: Sequence[Sequence[float]]) -> float:
    """A success rate that *looks* right: an episode counts if the object was at its goal at any step."""
    return float(np.mean([max(r, default=0.0) > 0 for r in rewards_per_episode]))


# ------------------------------------------------------------------------------------------------ the widget
def evaluation_spread(episodes: int = 20, true_rate: float = 0.75, evaluations: int = 1000, seed: int = 0
                      ) -> dict[str, Any]:
    """``evaluations`` simulated evaluations of a policy whose true success rate is ``true_rate``, each on
    ``episodes`` episodes (binomial): the measured rates, their sd, the binomial SE and the middle 95 %."""
    check_int("episodes", episodes, 1)
    check_int("evaluations", evaluations, 2)
    check_int("seed", seed, 0)
    if isinstance(true_rate, bool) or not 0.0 <= float(true_rate) <= 1.0:
        raise ValueError(f"true_rate={true_rate!r} is not allowed; use a success rate between 0 and 1.")
    rates = np.random.default_rng(seed).binomial(episodes, true_rate, size=evaluations) / episodes
    return {"episodes": episodes, "true_rate": float(true_rate), "rates": rates, "sd": float(rates.std(ddof=1)),
            "se": float(np.sqrt(true_rate * (1 - true_rate) / episodes)),
            "middle_95": (float(np.percentile(rates, 2.5)), float(np.percentile(rates, 97.5)))}


def plot_evaluation_spreads(runs: Sequence[tuple[int, str, Mapping[str, Any]]], marks: Mapping[str, float] | None = None):
    """The measured rates of every kept press as step histograms (the last bold, earlier ones faded), with
    optional vertical marks (label -> rate, e.g. the paper's numbers)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.8, 3.0))
    bins = np.linspace(-0.0125, 1.0125, 42)
    for i, (number, label, spread) in enumerate(runs):
        last = i == len(runs) - 1
        ax.hist(spread["rates"], bins=bins, histtype="step", lw=2.0 if last else 1.0, alpha=1.0 if last else 0.45,
                color=f"C{(number - 1) % 10}", density=True,
                label=f"{label}: sd {100 * spread['sd']:.1f} points")
    for j, (label, x) in enumerate((marks or {}).items()):
        ax.axvline(x, color="0.3", ls=":", lw=1)
        ax.text(x, 0.98 - 0.08 * j, f" {label}", transform=ax.get_xaxis_transform(), fontsize=7, va="top")
    ax.set(xlim=(0, 1), xlabel="measured success rate of one evaluation", ylabel="density")
    ax.set_title("each press adds a histogram of simulated evaluations; the latest is bold", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def evaluation_spread_widget(marks: Mapping[str, float] | None = None):
    """The chapter's widget: episodes per evaluation, the policy's true rate, how many evaluations and a seed ->
    the spread of measured rates; each press adds a histogram, earlier ones stay, faded. Nothing runs until
    **Simulate** is pressed (``ddpgfd_core.book.widgets.manual``)."""
    import ipywidgets as W
    from IPython.display import display

    from ddpgfd_core.book.widgets import STYLE, RunHistory, manual

    controls = dict(
        episodes=W.IntText(value=20, description="episodes per evaluation", style=STYLE),
        true_rate=W.FloatText(value=0.75, description="true success rate", style=STYLE),
        evaluations=W.IntText(value=1000, description="simulated evaluations", style=STYLE),
        seed=W.IntText(value=0, description="seed", style=STYLE),
    )
    history = RunHistory({k: c.value for k, c in controls.items()})

    def run(episodes: int, true_rate: float, evaluations: int, seed: int) -> dict[str, Any]:
        import matplotlib.pyplot as plt

        spread = evaluation_spread(episodes, true_rate, evaluations, seed)
        number = history.add(dict(episodes=episodes, true_rate=true_rate, evaluations=evaluations, seed=seed), spread)
        fig = plot_evaluation_spreads(history.labelled(), marks)
        display(fig)
        plt.close(fig)
        low, high = spread["middle_95"]
        print(f"run {number}: measured rates sd {100 * spread['sd']:.1f} points (binomial SE "
              f"{100 * spread['se']:.1f}); middle 95 % of evaluations [{100 * low:.0f}, {100 * high:.0f}] %")
        return spread

    return manual(run, "Simulate", history, "Clear histograms", **controls)



def _mcnemar_cases(a: Sequence[bool], b: Sequence[bool]) -> list[tuple]:
    rng = np.random.default_rng(3)
    return [(a, b), (b, a), ([True] * 5, [True] * 5), ([True, False, True], [False, True, False]),
            (list(rng.random(40) < 0.7), list(rng.random(40) < 0.4)), ([True] * 9 + [False], [False] * 10)]


check_mcnemar = FunctionCheck(
    mcnemar_exact_p, _mcnemar_cases, "my_mcnemar",
    doc="Exercise 1: ``check_mcnemar(my_mcnemar, a, b)``: ``my_mcnemar(a, b)`` -> McNemar's exact p, on the two "
        "policies' outcomes and hidden cases.",
    hint="Count only the episodes where the two disagree; test how they split against p = 0.5.")


def _lifted_share(outcomes: Mapping[str, Sequence[Mapping[str, Any]]]) -> float:
    w = where_lost(outcomes["ours"])
    return (w["lost in all"] - w["never lifted"]) / max(w["lost in all"], 1)


check_lifted_share = AnswerCheck(
    _lifted_share, rtol=1e-2,
    doc="Exercise 2: ``check_lifted_share(answer, outcomes)``, the fraction of ours' lost episodes that lifted the "
        "cube first.",
    hint="Lifted-and-lost over all lost; the two lifted kinds are the goal in the air and on the table.",
    explain="with fewer than ten losses, one episode moves this fraction by more than ten points: a place to look, "
            "not a finding; the older runs' 100-episode breakdowns above say more.")
check_rate = FunctionCheck(
    success_rate_at_end,
    lambda rewards: [(rewards["ours"],), (rewards["rainbow_ddpg"],), ([[0, 1, 0], [0, 0, 1]],),
                     ([[1, 1, 1, 0], [0, 0]],), ([[0, 0, 0, 1]],)], "my_rate",
    doc="Exercise 4: ``check_rate(my_rate, rewards)``: ``my_rate(rewards_per_episode)`` -> the success rate as the "
        "env defines it.",
    hint="Which step decides the env's is_success? An episode can reach the goal and leave it.")

__all__ = ["check_lifted_share", "check_mcnemar", "check_rate", "episode_outcome", "evaluation_spread", "evaluation_spread_widget", "FRESH_EVAL_SEED", "LIFT_M",
           "read_failure_modes", "buffer_contents", "buffer_pairs", "plot_buffer_contents", "outcome_breakdown", "outcome_strip", "peak_and_end",
           "plot_breakdown", "plot_evaluation_spreads", "plot_table1_curves", 
           "roll_out_policies", "SHIPPED_FIXED_POLICIES", "SHIPPED_STACK_POLICY", "success_rate_any_step", "success_rate_at_end",
           "Table1Row", "table1_lines", "table1_status", "TABLE1_TASK_NAMES", 
           "where_lost"]
