"""Chapter 04 (``notebooks/04_demo_reward_relabelling.ipynb``): the demo reward rules (the paper's ``all_ones``,
the fair Eq. 7 ``env``, Eq. 7 read literally ``sparse_last``), the critic's values of demo actions, the Q-filter,
the shipped full runs of ``ours`` against ``rainbow_ddpg``, and the chapter's exercise checkers."""

from __future__ import annotations

import glob
import json
import os
import tempfile
import time
from typing import Any, Callable, Sequence

import numpy as np

from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck
from ddpgfd_core.book.figures import policy_and_q
from ddpgfd_core.book.runtime import (BUFFER_5E4_DIR, FIDELITY_DIR, POINT_REACH, RESULTS_DIR, RunResult, by_size,
                                      check_int, entry_finished, entry_progress, run_config)
from ddpgfd_core.presets import make_config
from ddpgfd_core.run.demos import collect_demos, save_demos
from ddpgfd_core.algo.replay import relabel_demo_rewards


def demo_reward_config(demo_reward: str = "all_ones", *, steps: int | None = None, seed: int = 0,
                       lambda_bc: float = 5.0, q_filter: bool = True, demo_episodes: int = 10,
                       pretrain_steps: int | None = None) -> Any:
    """Chapter 04's run: the paper's agent (``make_config("ours")``, state actor) on PointReach with scripted demos
    whose rewards follow ``demo_reward`` (``all_ones`` = the paper, ``env`` = the fair Eq. 7 of the
    ``rainbow_ddpg`` preset, ``sparse_last`` = Eq. 7 read literally, ``sparse_cut``)."""
    steps = steps if steps is not None else by_size(600, 3000)
    check_int("steps", steps, 1)
    pretrain_steps = pretrain_steps if pretrain_steps is not None else by_size(100, 500)
    return make_config("ours", **POINT_REACH, steps=steps, seed=seed, demo_reward=demo_reward, lambda_bc=lambda_bc,
                       q_filter=q_filter, demo_episodes=demo_episodes, pretrain_steps=pretrain_steps, lr_actor=1e-3,
                       eval_every=max(steps // 10, 50))


def train_demo_reward(demo_reward: str = "all_ones", *, steps: int | None = None, seed: int = 0, lambda_bc: float = 5.0,
                      q_filter: bool = True, live: Callable[[RunResult], None] | None = None) -> RunResult:
    """Train chapter 04's run (see :func:`demo_reward_config`)."""
    return run_config(demo_reward_config(demo_reward, steps=steps, seed=seed, lambda_bc=lambda_bc,
                                         q_filter=q_filter), live)


def shipped_demo_path(task: str, action_dims: int) -> str | None:
    """The demo file a training run of ``task`` reads by default (``build.default_demo_path``: the shipped
    ``data/demos/<task>_<action_dims>d.npz``) as an absolute path, or None when it is not there."""
    from ddpgfd_core.run.build import default_demo_path

    path = default_demo_path(task, action_dims).resolve()
    return str(path) if path.is_file() else None


def demo_file(task: str, action_dims: int, episodes: int, seed: int = 0) -> str:
    """A demo file to train from: the shipped one when it exists, else ``episodes`` freshly recorded demos (from
    ``seed``) saved in a temporary folder. Prints which."""
    path = shipped_demo_path(task, action_dims)
    if path is not None:
        print(f"using the shipped demo file data/demos/{os.path.basename(path)}")
        return path
    path = os.path.join(tempfile.mkdtemp(prefix="ddpgfd-book-"), f"{task}_{action_dims}d.npz")
    save_demos(collect_demos(task, action_dims, episodes, seed), path, command=f"book.demo_file(seed={seed})")
    print(f"no shipped demo file for {task} {action_dims}-D: recorded {episodes} demos from seed {seed} instead")
    return path


def demo_q_values(agent: Any, episode: Any) -> tuple[np.ndarray, np.ndarray]:
    """Q1(s_t, a_t) for a demo's own actions and Q1(s_t, pi(s_t)) for the actor's, along one episode: (T,), (T,),
    on the agent's normalised inputs (``book.policy_and_q``)."""
    state = np.asarray(episode.obs["state"][:-1], np.float32)
    _, q_demo = policy_and_q(agent, state, np.asarray(episode.actions, np.float32))
    _, q_pi = policy_and_q(agent, state)
    return q_demo, q_pi


def pretrain_on_demos(demo_path: str, demo_reward: str, updates: int, chunk: int = 50, seed: int = 0,
                      demo_episodes: int = 10, **overrides: Any) -> dict[str, Any]:
    """Pre-train the paper's agent (state actor) on Kuka pick-and-place demos only, recording diagnostics.

    Builds the parts of a run (``build.build_run``: agent, replay buffer with the demos) for
    ``make_config("ours", obs="state", demo_reward=...)`` with the demo file at ``demo_path``, and calls
    ``agent.pretrain`` in chunks of ``chunk`` updates (what ``Trainer.run`` does before its first env step).
    Returns the parts (``parts.agent``, ``parts.replay``; their envs closed) and per-chunk means of q_demo,
    q_pi_demo, q_filter_pass, ...
    """
    from ddpgfd_core.run.build import build_run

    settings = dict(task="pick_and_place", obs="state", action_dims=5, steps=1, seed=seed, demo_reward=demo_reward,
                    demo_path=demo_path, demo_episodes=demo_episodes, pretrain_steps=updates, eval_episodes=1,
                    progress=False, capacity=1000, actor_hidden=(128, 128), critic_hidden=(128, 128))
    config = make_config("ours", **{**settings, **overrides})
    parts = build_run(config)
    parts.close()
    rows, done = [], 0
    start = time.perf_counter()
    while done < updates:
        n = min(chunk, updates - done)
        means = parts.agent.pretrain(parts.replay, n, config.train.batch_size, config.replay.beta0)
        done += n
        rows.append({"updates": done, **means})
    return {"parts": parts, "config": config, "rows": rows, "seconds": time.perf_counter() - start}


def plot_pretraining(runs: dict[str, dict[str, Any]], gamma: float = 0.98):
    """Per demo-reward rule: Q1 of demo actions and of the actor's actions, and the Q-filter pass rate."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for rule, run in runs.items():
        u = [r["updates"] for r in run["rows"]]
        line, = axes[0].plot(u, [r.get("q_demo", np.nan) for r in run["rows"]], label=f"{rule}: Q1(s, a_D)")
        axes[0].plot(u, [r.get("q_pi_demo", np.nan) for r in run["rows"]], ls="--", color=line.get_color(),
                     label=f"{rule}: Q1(s, pi(s))")
        axes[1].plot(u, [r.get("q_filter_pass", np.nan) for r in run["rows"]], label=rule, color=line.get_color())
    axes[0].axhline(1 / (1 - gamma), color="k", ls=":", lw=1, label="1/(1-gamma)")
    axes[0].set(xlabel="pre-training updates", ylabel="mean over demo samples", title="critic values on demo states")
    axes[0].legend(fontsize=8, ncol=2, loc="upper left")
    axes[1].set(xlabel="pre-training updates", ylim=(-0.03, 1.03),
                title="Q-filter pass rate: share of demo samples\nwith Q1(s, a_D) > Q1(s, pi(s))")
    axes[1].legend(fontsize=9)
    fig.tight_layout()
    return fig


def demo_value_if_terminal(rule: str, horizon: int, gamma: float) -> np.ndarray:
    """Q_t (T,) of the demo's own actions if the episode *ended* (terminally) after ``horizon`` steps.

    ``all_ones``: sum_{i=t}^{T-1} gamma^(i-t) = (1 - gamma^(T-t)) / (1 - gamma); ``sparse_last`` (Eq. 7):
    gamma^(T-1-t). The book's episodes end by time limit instead, so the critic bootstraps past T.
    """
    t = np.arange(horizon)
    if rule == "all_ones":
        return (1.0 - gamma ** (horizon - t)) / (1.0 - gamma)
    if rule == "sparse_last":
        return gamma ** (horizon - 1 - t)
    raise ValueError(f"rule={rule!r} is not allowed; use 'all_ones' or 'sparse_last'.")


def discounted_values(rewards: Sequence[float], gamma: float) -> np.ndarray:
    """Q_t = sum_{i=t}^{T-1} gamma^(i-t) r_i (T,): the value of each step's own action if the episode *ended*
    (terminally) after its last step and the same actions were taken."""
    out, total = np.zeros(len(rewards)), 0.0
    for t in range(len(rewards) - 1, -1, -1):
        total = float(rewards[t]) + gamma * total
        out[t] = total
    return out


def plot_q_along_demo(runs: dict[str, dict[str, Any]], episode: Any, gamma: float = 0.98):
    """After pre-training under each rule: Q1(s_t, a_t) along one held-out demo, beside the values the rule's
    rewards would give if the episode ended terminally at T (dotted) and the bootstrapped fixed point 1/(1-gamma)."""
    import matplotlib.pyplot as plt

    from ddpgfd_core.algo.replay import first_success_step, relabel_demo_rewards

    fig, axes = plt.subplots(1, len(runs), figsize=(3.6 * len(runs), 3.4), squeeze=False, sharey=True)
    first = first_success_step(episode.rewards)
    for ax, (rule, run) in zip(axes[0], runs.items()):
        q_demo, q_pi = demo_q_values(run["parts"].agent, episode)
        t = np.arange(len(q_demo))
        ax.plot(t, q_demo, label="Q1(s_t, a_D,t): demo action")
        ax.plot(t, q_pi, label="Q1(s_t, pi(s_t)): actor's action", ls="--")
        rewards = relabel_demo_rewards(episode.rewards, episode.success, rule)
        if len(rewards) == len(q_demo):
            ax.plot(t, discounted_values(rewards, gamma), ls=":", color="k", label="its rewards' value if T were terminal")
        ax.axhline(1 / (1 - gamma), color="0.5", lw=0.8)
        if first is not None:
            ax.axvspan(first, len(q_demo) - 1, color="tab:green", alpha=0.08, lw=0)
        ax.set(xlabel="step t of the held-out demo", title=f"{rule}: after {run['rows'][-1]['updates']} updates")
        ax.legend(fontsize=8, loc="upper left")
    axes[0][0].set_ylabel("Q1 (green: the object at its goal)")
    fig.tight_layout()
    return fig


def full_run_curves(methods: Sequence[str] | None = None, folder: str | None = None) -> list[dict[str, Any]]:
    """Full-run learning curves shipped by ``benchmarks/learning.py``: ``data/results/learning_<task>_<method>_<obs>``
    ``.json`` (command, commit, seeds, final success) and ``.csv`` (one row per evaluation and seed).

    Returns one dict per file pair (``task``, ``method``, ``obs``, ``record``, ``rows``), only for ``methods`` if
    given and never for variants (runs with overrides, ``--variant``); an empty list when none is shipped yet.
    """
    import csv

    folder = folder or RESULTS_DIR
    runs = []
    for json_path in sorted(glob.glob(os.path.join(folder, "learning_*.json"))):
        csv_path = json_path[: -len(".json")] + ".csv"
        record = json.load(open(json_path))
        if not os.path.isfile(csv_path) or (methods is not None and record.get("method") not in methods):
            continue
        if record.get("variant"):  # runs with overrides (e.g. 100 demos) are not the preset's curves
            continue
        with open(csv_path, newline="") as f:
            rows = [{k: float(v) if v not in ("", None) else float("nan") for k, v in row.items()}
                    for row in csv.DictReader(f)]
        runs.append({"name": os.path.basename(json_path)[: -len(".json")], "task": record.get("task"),
                     "method": record.get("method"), "obs": record.get("obs"), "record": record, "rows": rows})
    return runs


RATES = ("success_rate", "q_filter_pass", "train_success_rate", "demo_fraction", "is_ess")
"""Metrics that are shares in [0, 1] (plotted on a fixed 0-1 axis)."""


def plot_full_runs(runs: list[dict[str, Any]], keys: Sequence[str] = ("success_rate", "q_filter_pass"),
                   width: float = 3.4):
    """One row of panels per task: each metric against env steps, the mean over seeds (thick) and each seed (thin),
    one colour per method, labelled with the method's demo-reward rule."""
    import matplotlib.pyplot as plt

    tasks = sorted({r["task"] for r in runs})
    fig, axes = plt.subplots(len(tasks), len(keys), figsize=(width * len(keys), 3.4 * len(tasks)), squeeze=False)
    for row, task in zip(axes, tasks):
        for run in (r for r in runs if r["task"] == task):
            rule = make_config(run["method"]).replay.demo_reward
            seeds = sorted({int(x["seed"]) for x in run["rows"]})
            for ax, key in zip(row, keys):
                steps = sorted({x["env_steps"] for x in run["rows"]})
                values = [[x[key] for x in run["rows"] if x["env_steps"] == t and np.isfinite(x[key])] for t in steps]
                mean = [float(np.mean(v)) if v else np.nan for v in values]
                line, = ax.plot(steps, mean, lw=2, label=f"{run['method']} ({rule}), {len(seeds)} seeds")
                for seed in seeds:
                    mine = [x for x in run["rows"] if int(x["seed"]) == seed]
                    ax.plot([x["env_steps"] for x in mine], [x[key] for x in mine], lw=0.6, alpha=0.5,
                            color=line.get_color())
                ax.set(xlabel="env steps", title=f"{task}, {run['obs']}: {key}")
                if key in RATES:
                    ax.set_ylim(-0.03, 1.03)
                ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


"""The shipped full runs of ``ours`` and ``rainbow_ddpg`` with the fidelity fixes: by default the rerun with the
5e4-slot replay buffer (``data/results/fidelity_5e4_buffer/``); ``FIDELITY_DIR`` holds the whole-run buffer's
(``bash benchmarks/fidelity_runs.sh aggregate``): ``curves.csv`` (one row per evaluation and seed) and
``summary.json``."""


def fidelity_runs(folder: str = BUFFER_5E4_DIR) -> dict[str, Any]:
    """The shipped full runs in ``folder``: ``runs`` (one dict per *finished* task, method and obs: ``rows`` of
    ``curves.csv`` as floats, and the ``entry`` of ``summary.json`` with seeds, env steps, last-evaluation and
    final-test success per seed), ``unfinished`` (the entries still in progress, the same dicts plus ``progress``,
    a line from ``entry_progress``; never part of ``runs``), and the summary's ``command``, ``commit`` and
    ``machine``. A finished entry is one where every seed reached its budget and was final-tested
    (``entry_finished``)."""
    import csv

    with open(os.path.join(folder, "summary.json")) as f:
        summary = json.load(f)
    with open(os.path.join(folder, "curves.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    text = ("task", "method", "obs")
    runs, unfinished = [], []
    for entry in summary["entries"]:
        mine = [{k: (v if k in text else float(v) if v not in ("", None) else float("nan")) for k, v in r.items()}
                for r in rows if all(r[k] == str(entry[k]) for k in text)
                and int(r["action_dims"]) == entry["action_dims"]]
        run = {"task": entry["task"], "method": entry["method"], "obs": entry["obs"], "entry": entry, "rows": mine}
        if entry_finished(entry):
            runs.append(run)
        else:
            unfinished.append({**run, "progress": entry_progress(entry)})
    return {"runs": runs, "unfinished": unfinished, "command": summary["command"], "commit": summary["commit"],
            "machine": summary["machine"], "final_test_episodes": summary.get("final_test_episodes")}


def preset_differences(a: str, b: str, **settings: Any) -> dict[str, tuple[Any, Any]]:
    """``{"section.field": (value in a, value in b)}`` for every field where ``make_config(a, **settings)`` and
    ``make_config(b, **settings)`` differ."""
    x, y = make_config(a, **settings).to_dict(), make_config(b, **settings).to_dict()
    return {f"{part}.{key}": (x[part][key], y[part][key]) for part in ("env", "agent", "replay", "train")
            for key in x[part] if x[part][key] != y[part][key]}


# ----------------------------------------------------------------------------------------------- exercises
def _relabel_cases(seed: int = 0) -> list[tuple]:
    rng = np.random.default_rng(seed)
    cases = [(np.array([0, 0, 0, 1, 1, 1], np.float32), True, "sparse_last"),
             (np.array([0, 0, 0, 1, 1, 1], np.float32), True, "all_ones"),
             (np.array([0, 0, 0, 1, 1, 1], np.float32), True, "env"),
             (np.array([0, 0, 0, 0], np.float32), False, "all_ones"),
             (np.array([0, 1, 0, 0], np.float32), False, "sparse_last")]
    for rule in ("all_ones", "sparse_last", "env"):
        for _ in range(2):
            t, first = int(rng.integers(5, 51)), int(rng.integers(1, 5))
            r = np.zeros(t, np.float32)
            r[t - first - int(rng.integers(0, 20)) % (t - first):] = 1.0
            cases.append((r, bool(rng.random() < 0.8), rule))
    return cases


check_relabel = FunctionCheck(
    relabel_demo_rewards, _relabel_cases, "my_relabel",
    doc="Exercise 4: ``fn(rewards, success, rule)`` for the rules all_ones, sparse_last and env against "
        "``replay.relabel_demo_rewards`` on hidden demos.",
    hint="return an array as long as the demo; which demos does a rule change at all? (a failed demo keeps what the "
         "env paid, under every rule).")



check_time_free_q = AnswerCheck(
    lambda: 1 / (1 - 0.99), doc="Exercise 1: the time-free Q of a demo step when every step earns 1, gamma = 0.99.",
    hint="every step of a demonstration now earns 1 and nothing ends the sum: add up gamma^i for i = 0, 1, 2, ... "
         "(chapter 01's time-free Q).",
    explain="the top of the feasible range of chapter 01, for this gamma.")
check_sparse_last_value = AnswerCheck(
    lambda: demo_value_if_terminal("sparse_last", horizon=40, gamma=0.98)[0],
    doc="Exercise 2: the first action's value under the sparse_last rule, T = 40, gamma = 0.98.",
    hint="only the reward of the last step, 39 steps after the first action, counts: discount it once per step in "
         "between.",
    explain="compare it with the first action's value under all ones (book.demo_value_if_terminal) at the same T.")


def _final_test_gap(fidelity: dict[str, Any]) -> float:
    tests = {run["method"]: run["entry"]["test_mean"] for run in fidelity["runs"] if run["task"] == "pick_and_place"}
    return 100 * (tests["ours"] - tests["rainbow_ddpg"])


check_final_test_gap = AnswerCheck(
    _final_test_gap, rtol=0.05,
    doc="Exercise 6: ``check_final_test_gap(answer, fidelity)``, the mean final test of ours minus rainbow_ddpg's "
        "on pick-and-place in percentage points, from the runs the chapter read.",
    hint="the entries of fidelity['runs'] hold 'test_mean' (a share, not a percentage) for each method; subtract "
         "rainbow_ddpg's from ours and multiply by 100.",
    explain="now compare it with max - min of each method's 'final_test' list.")


def demo_reward_widget() -> Any:
    """The chapter's widget: train the paper's agent on PointReach with a demo-reward rule, BC weight and Q-filter of your
    choice; watch success, the critic's value of demo actions and the Q-filter pass rate; each press adds a curve,
    earlier ones stay, faded."""
    import ipywidgets as W

    from ddpgfd_core.book.widgets import (STYLE, RunHistory, defaults, float_box, int_box, manual, run_line,
                                          train_live)
    from ddpgfd_core.config import DEMO_REWARDS

    keys = ("success_rate", "q_demo", "q_filter_pass")
    controls = dict(
        demo_reward=W.Dropdown(options=list(DEMO_REWARDS), value="all_ones", description="demo reward",
                               style=STYLE),
        lambda_bc=float_box(5.0, "BC weight lambda_bc"), q_filter=W.Checkbox(value=True, description="Q-filter"),
        steps=int_box(by_size(600, 3000), "env steps"), seed=int_box(0, "seed"),
    )
    history = RunHistory(defaults(controls))

    def run(demo_reward: str, lambda_bc: float, q_filter: bool, steps: int, seed: int) -> RunResult:
        settings = dict(demo_reward=demo_reward, lambda_bc=lambda_bc, q_filter=q_filter, steps=steps, seed=seed)
        config = demo_reward_config(demo_reward=demo_reward, steps=steps, seed=seed, lambda_bc=lambda_bc,
                                    q_filter=q_filter)  # checks every value first
        number, result = train_live(lambda live: run_config(config, live=live), keys,
                                    "the paper's agent on PointReach", history, settings)
        print(run_line(number, result, history))
        return result

    return manual(run, "Train", history, "Clear curves", **controls)


__all__ = ["demo_reward_widget", "check_final_test_gap", "check_sparse_last_value", "check_time_free_q", "check_relabel", "demo_file", "demo_q_values", "demo_reward_config", "demo_value_if_terminal",
           "discounted_values", "FIDELITY_DIR", "fidelity_runs", "full_run_curves", "plot_full_runs",
           "plot_pretraining", "plot_q_along_demo", "preset_differences",
           "pretrain_on_demos", "RATES", "shipped_demo_path", "train_demo_reward"]
