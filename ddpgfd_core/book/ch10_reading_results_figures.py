"""Chapter 10's figures and its widget; the computations they draw are in ``ch10_reading_results`` (the book
re-exports both modules)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ddpgfd_core.book.ch10_reading_results import RULES, ResultSet, claim_rates, exact_bootstrap, exact_percentile_ci
from ddpgfd_core.analysis.statistics import binomial_se, success_ci


def plot_seed_curves(curves: dict[tuple[str, int], dict[str, np.ndarray]], results: ResultSet):
    """Every evaluation of every run (thin: one seed; thick: the mean over seeds), and each seed's final test on
    the right with its Wilson 95 % interval."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.0, 3.4), dpi=100)
    colours = {"ours": "tab:blue", "rainbow_ddpg": "tab:orange"}
    slot = 0.0  # where this method's final tests start, right of the curves (one slot per seed, a gap between)
    for method, runs in results.runs.items():
        colour = colours.get(method, "tab:gray")
        mine = [curves[(method, s)] for s in runs.seeds if (method, s) in curves]
        for c in mine:
            ax.plot(c["env_steps"], 100 * c["success_rate"], color=colour, lw=0.7, alpha=0.45)
        steps = mine[0]["env_steps"]
        ax.plot(steps, 100 * np.mean([c["success_rate"] for c in mine], axis=0), color=colour, lw=2.2,
                label=f"{method}: mean of {len(mine)} seeds (20 episodes each point)")
        end = steps[-1]
        for i, score in enumerate(runs.final_test):
            k = round(score * runs.test_episodes)
            low, high = success_ci(k, runs.test_episodes)
            x = end * 1.04 + (slot + i) * end * 0.012
            ax.errorbar(x, 100 * score, yerr=[[100 * (score - low)], [100 * (high - score)]], fmt="o", ms=3.5,
                        color=colour, capsize=2, lw=1)
        slot += len(runs.final_test) + 0.5
    ax.axvline(steps[-1] * 1.02, color="0.7", lw=0.8)
    ax.text(steps[-1] * 1.03, 3, "final tests\n(100 ep.)", fontsize=8, color="0.3")
    ax.set(xlabel="env steps", ylabel="success rate (%)", ylim=(0, 100),
           title=f"{results.task}, {results.obs}: periodic evaluations and final tests (Wilson 95 % CIs)")
    ax.legend(fontsize=8, loc="lower center")
    fig.tight_layout()
    return fig


def plot_binomial_se(p: float = 0.74, marks: Sequence[int] = (10, 20, 50, 100)):
    """The binomial standard error of a success rate against the number of episodes, at rate ``p``."""
    import matplotlib.pyplot as plt

    n = np.arange(5, 501)
    fig, ax = plt.subplots(figsize=(6.0, 2.8), dpi=100)
    ax.plot(n, 100 * binomial_se(p, n), color="tab:blue")
    for m in marks:
        se = 100 * binomial_se(p, m)
        ax.plot(m, se, "o", color="tab:red", ms=4)
        ax.annotate(f"{m} ep.: {se:.1f}", (m, se), textcoords="offset points", xytext=(6, 4), fontsize=8)
    ax.set(xscale="log", xlabel="episodes in one evaluation", ylabel="standard error (points)",
           title=f"binomial standard error at a success rate of {100 * p:.0f} %")
    fig.tight_layout()
    return fig


def plot_exact_bootstrap(values: Sequence[float], label: str = ""):
    """The exact bootstrap distribution of the mean of a few values, with its 2.5 % and 97.5 % quantiles."""
    return plot_exact_bootstraps({label: values})


def plot_exact_bootstraps(samples: dict[str, Sequence[float]]):
    """:func:`plot_exact_bootstrap` for each of a few samples (label -> values), one panel each on one x axis:
    each distinct resample mean a bar (narrower where the means lie closer), the data dotted, the 95 % CI red."""
    import matplotlib.pyplot as plt

    if not samples:
        raise ValueError("plot_exact_bootstraps needs at least one sample (label -> values).")
    fig, axes = plt.subplots(len(samples), 1, figsize=(6.0, 2.4 * len(samples)), dpi=100, sharex=True,
                             squeeze=False)
    for ax, (label, values) in zip(axes[:, 0], samples.items()):
        dist = exact_bootstrap(values)
        low, high = exact_percentile_ci(values)
        means = np.array([100 * m for m, _ in dist])
        width = 0.8 if means.size < 2 else min(0.8, 0.9 * float(np.diff(means).min()))
        ax.bar(means, [100 * p for _, p in dist], width=width, color="tab:blue")
        for v in np.asarray(values, float):
            ax.axvline(100 * v, color="0.5", lw=0.8, ls=":")
        for q in (low, high):
            ax.axvline(100 * q, color="tab:red", lw=1.5)
        n = len(values)
        ax.set(ylabel="probability (%)", title=f"all {n}^{n} = {n ** n:,} bootstrap resamples of {label}: 95 % CI = "
                                               f"[{100 * low:.0f}, {100 * high:.0f}] (red), data dotted")
        ax.title.set_fontsize(9)
    axes[-1, 0].set_xlabel("mean of a resample (%)")
    fig.tight_layout()
    return fig


def plot_coverage(coverage: dict[str, Any]):
    """Coverage of each nominal 95 % interval against the number of seeds."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 2.9), dpi=100)
    for name, values in coverage["coverage"].items():
        ax.plot(coverage["ns"], [100 * v for v in values], "o-", label=name)
    ax.axhline(100 * coverage["confidence"], color="0.4", ls="--", lw=1)
    ax.set(xlabel="seeds", ylabel="contains the true mean (%)", ylim=(0, 102), xticks=coverage["ns"],
           title=f"coverage of nominal {100 * coverage['confidence']:.0f} % intervals ({coverage['trials']} "
                 f"simulated sets each)")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_claim_curve(curve: dict[str, Any]):
    """How often each rule claims a difference, against the number of seeds, one line per gap and rule."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.0), dpi=100)
    styles = {"cis_apart": "-", "difference": "--"}
    names = {"cis_apart": "the two CIs do not overlap", "difference": "CI of the difference excludes 0"}
    for g in curve["gaps"]:
        for rule in RULES:
            ax.plot(curve["ns"], [100 * v for v in curve["rates"][g][rule]], "o" + styles[rule],
                    color="tab:red" if g == 0 else "tab:blue", label=f"true gap {100 * g:.0f} points: {names[rule]}")
    ax.axhline(5, color="0.4", ls=":", lw=1)
    ax.text(curve["ns"][-1], 6, "5 %: the false claims a 95 % CI of the difference allows", fontsize=7,
            ha="right", color="0.3")
    ax.set(xlabel="seeds per method", ylabel="experiments claiming a gap (%)", ylim=(0, 100), xticks=curve["ns"])
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_claims(rates: dict[str, Any]):
    """The first simulated experiments of :func:`claim_rates`: each method's mean and 95 % CI, side by side."""
    import matplotlib.pyplot as plt

    ex = rates["examples"]
    k = len(ex["apart"])
    fig, ax = plt.subplots(figsize=(7.0, 2.6), dpi=100)
    for name, shift, colour in (("a", -0.15, "tab:orange"), ("b", 0.15, "tab:blue")):
        mean, low, high = ex[name]
        ax.errorbar(np.arange(k) + shift, 100 * mean, yerr=[100 * (mean - low), 100 * (high - mean)], fmt="o",
                    ms=3, color=colour, lw=1, label="A (worse by the gap)" if name == "a" else "B")
    for i in np.flatnonzero(ex["apart"]):
        ax.axvspan(i - 0.45, i + 0.45, color="tab:green", alpha=0.15, lw=0)
    ax.set(xlabel="simulated experiment (green: CIs apart)", ylabel="mean final test (%)",
           title=f"{rates['n_seeds']} seeds, true gap {100 * rates['gap']:.0f} points, spread "
                 f"{100 * rates['spread']:.0f}, {rates['episodes']} episodes: CIs apart in "
                 f"{100 * rates['cis_apart']:.0f} % of {rates['trials']}")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def claim_verdict(rates: dict[str, Any]) -> str:
    """One line on a :func:`claim_rates` result: its settings and how often each rule claimed the gap."""
    return (f"{rates['n_seeds']} seeds per method, true gap {100 * rates['gap']:.0f} points, spread "
            f"{100 * rates['spread']:.0f} points, {rates['episodes']} test episodes: CIs apart in "
            f"{100 * rates['cis_apart']:.0f} % of {rates['trials']} experiments, CI of the difference excludes 0 in "
            f"{100 * rates['difference']:.0f} % (seed {rates['seed']})")


def claim_experiment(n_seeds: int = 3, gap: float = 0.10, spread: float = 0.10, episodes: int = 100,
                     trials: int = 400, seed: int = 0, base: float = 0.74) -> dict[str, Any]:
    """:func:`claim_rates` with a one-line verdict and :func:`plot_claims` (the widget's press, without its
    history of runs)."""
    import matplotlib.pyplot as plt

    rates = claim_rates(n_seeds, gap, spread=spread, episodes=episodes, base=base, trials=trials, seed=seed)
    print(claim_verdict({**rates, "seed": seed}))
    plot_claims(rates)
    plt.show()
    return rates


def plot_claim_history(runs: Sequence[tuple[int, str, dict[str, Any]]]):
    """The widget's figure: for every run kept, ``(number, label, claim_rates result)``, how often each rule
    claimed the gap, with the Wilson 95 % interval of that rate over the simulated experiments (the latest run
    on top, bold; earlier ones faded)."""
    import matplotlib.pyplot as plt

    if not runs:
        raise ValueError("runs=[] is not allowed; press Simulate first.")
    n = len(runs)
    fig, ax = plt.subplots(figsize=(7.6, 1.5 + 0.42 * n), dpi=100)
    bars = (("cis_apart", 0.18, "tab:orange", "the two CIs do not overlap"),
            ("difference", -0.18, "tab:blue", "CI of the difference excludes 0"))
    for i, (_, _, rates) in enumerate(runs):
        y, fade = n - 1 - i, 1.0 if i == n - 1 else 0.45
        for rule, dy, colour, name in bars:
            rate = rates[rule]
            low, high = success_ci(round(rate * rates["trials"]), rates["trials"])
            ax.barh(y + dy, 100 * rate, height=0.34, color=colour, alpha=fade, label=name if i == n - 1 else None,
                    xerr=[[100 * max(rate - low, 0.0)], [100 * max(high - rate, 0.0)]],
                    error_kw=dict(lw=0.8, capsize=2, alpha=fade))
    ax.axvline(5, color="0.4", ls=":", lw=1, label="5 %: the false claims a 95 % CI of the difference allows")
    ax.set_yticks(range(n), [label for _, label, _ in reversed(runs)], fontsize=8)
    ax.set(xlim=(0, 100), ylim=(-0.6, n - 0.4), xlabel="simulated experiments claiming a gap (%)")
    ax.set_title("each press adds a pair of bars (Wilson 95 % CI over the experiments); the latest is drawn bold",
                 fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    return fig


def claim_widget():
    """The chapter's widget: number of seeds, true gap, spread and test episodes -> how often the gap is claimed.
    Each press adds a pair of bars labelled "run N: <settings that differ>", earlier ones stay, faded, above the
    press's first simulated experiments; "Clear bars" starts a new comparison. Nothing runs until **Simulate** is
    pressed (``ddpgfd_core.book.widgets.manual``)."""
    import ipywidgets as W
    import matplotlib.pyplot as plt
    from IPython.display import display

    from ddpgfd_core.book.widgets import STYLE, RunHistory, manual

    controls = dict(
        n_seeds=W.IntSlider(value=3, min=2, max=40, description="seeds per method", style=STYLE),
        gap=W.FloatSlider(value=0.10, min=0.0, max=0.4, step=0.01, description="true gap", style=STYLE),
        spread=W.FloatSlider(value=0.10, min=0.0, max=0.3, step=0.01, description="spread between seeds (sd)",
                             style=STYLE),
        episodes=W.IntText(value=100, description="test episodes per seed", style=STYLE),
        trials=W.IntText(value=400, description="simulated experiments", style=STYLE),
        seed=W.IntText(value=0, description="seed", style=STYLE),
    )
    history = RunHistory({name: c.value for name, c in controls.items()})

    def run(n_seeds: int, gap: float, spread: float, episodes: int, trials: int, seed: int) -> dict[str, Any]:
        settings = dict(n_seeds=n_seeds, gap=gap, spread=spread, episodes=episodes, trials=trials, seed=seed)
        rates = claim_rates(n_seeds, gap, spread=spread, episodes=episodes, trials=trials, seed=seed)
        number = history.add(settings, rates)
        for fig in (plot_claim_history(history.labelled()), plot_claims(rates)):
            display(fig)
            plt.close(fig)
        print(f"run {number}: {claim_verdict({**rates, 'seed': seed})}")
        return rates

    return manual(run, "Simulate", history, "Clear bars", **controls)


__all__ = ["claim_experiment", "claim_verdict", "claim_widget", "plot_binomial_se", "plot_claim_curve", "plot_claim_history", "plot_claims", "plot_coverage", "plot_exact_bootstrap", "plot_exact_bootstraps", "plot_seed_curves"]
