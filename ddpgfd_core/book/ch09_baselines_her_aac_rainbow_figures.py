"""Chapter 09's figures and its widget; the computations are in ``ch09_baselines_her_aac_rainbow`` (the book
re-exports both modules)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ddpgfd_core.book.ch09_baselines_her_aac_rainbow import GOAL_RADIUS, WIDGET_METHODS, baseline_config
from ddpgfd_core.book.runtime import RunResult, by_size, run_config


def plot_before_after(before: Any, after: Any, methods: Sequence[str] = ("ours", "rainbow_ddpg")):
    """Each seed's final test (100 episodes) of ``methods`` in two result sets (``book.read_summary``): the
    sweep before the fidelity fixes and the rerun with them, with each method's mean as a bar (each method's number of
    seeds under each group)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 3.0), dpi=100)
    for j, (name, rs) in enumerate((("before the fixes", before), ("with the fixes", after))):
        for i, m in enumerate(methods):
            x = 3 * j + i
            scores = 100 * rs.runs[m].final_test
            ax.bar(x, scores.mean(), color=f"C{i}", alpha=0.35, width=0.8,
                   label=f"{m} (mean)" if j == 0 else None)
            ax.plot(np.full(scores.size, x), scores, "o", color=f"C{i}", ms=5)
    counts = ["seeds: " + ", ".join(f"{m} {rs.runs[m].final_test.size}" for m in methods) for rs in (before, after)]
    ax.set_xticks([0.5, 3.5], [f"before the fixes\n(rainbow_ddpg: sparse_last)\n{counts[0]}",
                               f"with the fixes\n(rainbow_ddpg: env)\n{counts[1]}"])
    ax.set(ylabel="final test success (%)", ylim=(0, 100), title="pick-and-place, state, 2e5 steps: "
                                                                   "each dot one seed on 100 episodes")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def plot_hindsight(displacement: dict[str, np.ndarray], stats: dict[str, dict[str, Any]], units: dict[str, float]):
    """Left: each episode's largest object displacement (in the task's success radii, ``units``); right: where the
    hindsight goals of each set of episodes lie (at the object's start or elsewhere), and how many are rewarded."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11.0, 3.4), dpi=100)
    low = 1e-2
    for i, (name, moved) in enumerate(displacement.items()):
        x = np.sort(np.maximum(moved / units[name], low))
        axes[0].step(x, np.arange(1, x.size + 1) / x.size, where="post", color=f"C{i}", label=name)
    axes[0].axvline(1.0, color="k", ls=":", lw=1)
    axes[0].text(1.05, 0.05, "one success radius", fontsize=7)
    axes[0].set_xscale("log")
    axes[0].set(xlabel="largest displacement of the object / success radius",
                ylabel="share of episodes (cumulative)", title="how far the object ever got from its start",
                xlim=(low * 0.8, None), ylim=(0, 1.02))
    axes[0].legend(fontsize=7, loc="center left")
    names = list(stats)
    y = np.arange(len(names))
    at = np.array([stats[n]["goal_at_start"] for n in names])
    rew = np.array([stats[n]["rewarded_relabelled"] for n in names])
    axes[1].barh(y, at, color="tab:red", alpha=0.8, label="goal = where the object started")
    axes[1].barh(y, 1 - at, left=at, color="tab:green", alpha=0.8, label="goal somewhere else")
    axes[1].plot(rew, y, "kD", ms=6, label="rewarded (r = 1) after relabelling")
    axes[1].set_yticks(y, names, fontsize=8)
    axes[1].set(xlim=(0, 1.02), xlabel="share of relabelled transitions", title="the hindsight goals HER draws")
    axes[1].invert_yaxis()
    axes[1].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.28), ncol=2, frameon=False)
    fig.tight_layout()
    return fig


def plot_baselines(results: dict[str, list[RunResult]], keys: Sequence[str] = ("success_rate", "q_mean")):
    """Chapter 04's mean-and-seeds figure (``book.plot_rule_comparison``) for the presets' runs; an evaluation
    before the first update has no ``q_mean`` in any seed, and is left out of the mean without a warning."""
    import warnings

    from ddpgfd_core.book.figures import plot_rule_comparison

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Mean of empty slice", RuntimeWarning)
        fig = plot_rule_comparison(results, keys)
    fig.set_dpi(100)
    return fig


def baseline_widget():
    """The chapter's widget: pick a preset, a goal radius, a number of env steps and a seed, press **Train**; each
    press adds a curve, earlier ones stay, faded. Nothing runs before the press (``ddpgfd_core.book.widgets.manual``)."""
    import ipywidgets as W

    from ddpgfd_core.book import widgets as wd

    keys = ("success_rate", "q_mean")
    controls = dict(
        method=W.Dropdown(options=list(WIDGET_METHODS), value="her", description="method (preset)", style=wd.STYLE),
        goal_threshold=W.FloatText(value=GOAL_RADIUS, description="goal radius", style=wd.STYLE),
        steps=W.IntText(value=by_size(300, 3000), description="env steps", style=wd.STYLE),
        seed=W.IntText(value=0, description="seed", style=wd.STYLE),
    )
    history = wd.RunHistory({name: c.value for name, c in controls.items()})

    def run(method: str, goal_threshold: float, steps: int, seed: int) -> RunResult:
        settings = dict(method=method, goal_threshold=goal_threshold, steps=steps, seed=seed)
        config = baseline_config(method, steps, seed, goal_threshold)  # checks every value first
        number, result = wd.train_live(lambda live: run_config(config, live=live), keys, "presets on PointReach",
                                       history, settings)
        print(wd.run_line(number, result, history, f"{method}, "))
        return result

    return wd.manual(run, "Train", history, "Clear curves", **controls)


__all__ = ["baseline_widget", "plot_baselines", "plot_before_after", "plot_hindsight"]
