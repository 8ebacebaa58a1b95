"""Chapter 03 (``notebooks/03_demonstrations_and_prioritized_replay.ipynb``): the replay buffer, how often demo
transitions are sampled (with the paper's single sum tree, or a fixed demo share of each batch), and the chapter's
exercise checkers."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ddpgfd_core.book.checks import FunctionCheck, verdict
from ddpgfd_core.book.figures import stage_starts
from ddpgfd_core.book.runtime import check_int


def plot_demo_timeline(episode: Any, stages: Sequence[str], title: str = ""):
    """The demo's stages over time with the object's height, the TCP's height and the gripper command."""
    import matplotlib.pyplot as plt

    from ddpgfd_core.envs.robot import ROBOT_OBS

    t = np.arange(len(episode) + 1)
    fig, ax = plt.subplots(figsize=(7.5, 3.0))
    ax.plot(t, episode.obs["achieved_goal"][:, 2] * 100, label="object height (cm)")
    ax.plot(t, episode.obs["observation"][:, ROBOT_OBS["tcp_pos"]][:, 2] * 100, label="TCP height (cm)")
    ax.plot(t[1:], episode.actions[:, -1] * 5 + 5, label="gripper command (-1..1, scaled)", ls=":")
    for i, (start, name) in enumerate(stage_starts(stages)):
        ax.axvline(start, color="0.6", lw=0.8)
        ax.text(start + 0.3, ax.get_ylim()[1] * (0.93 - 0.08 * (i % 2)), name, fontsize=8)
    ax.step(t[1:], episode.rewards * 2, where="post", label="reward x 2 (Eq. 8)", color="k", lw=1)
    ax.set_xlabel("step")
    ax.set_title(title or f"one scripted demo: stages and heights (success={episode.success})", fontsize=10)
    ax.legend(fontsize=8, loc="center right")
    fig.tight_layout()
    return fig


def plot_buffer_layout(replay: Any, title: str = ""):
    """The buffer's slots as a strip: demo episodes (orange), agent episodes (blue), empty slots (grey), and where
    the next agent episode will be written."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    d = replay.data
    n = d["valid"].shape[0]
    fig, ax = plt.subplots(figsize=(8.5, 1.7))
    ax.add_patch(Rectangle((0, 0), n, 1, color="0.9"))
    starts = sorted(set(d["episode_start"][d["used"]].tolist()))
    for k, start in enumerate(starts):
        end = int(d["episode_end"][start]) + 1
        demo = bool(d["is_demo"][start])
        shade = ("tab:orange", "#f5b971") if demo else ("tab:blue", "#8fb8de")
        ax.add_patch(Rectangle((start, 0), end - start, 1, color=shade[k % 2]))
    ax.annotate("next agent episode", xy=(replay.next_slot, 1.0), xytext=(replay.next_slot, 1.6), ha="center",
                fontsize=8, arrowprops={"arrowstyle": "->"})
    ax.axvline(replay.demo_size, color="k", lw=1)
    ax.set(xlim=(0, n), ylim=(0, 2), yticks=[], xlabel="slot (one per observation; shades alternate by episode)")
    ax.grid(False)
    ax.set_title(title or f"demo region: slots 0-{replay.demo_size - 1} (orange, never overwritten); "
                 f"agent region: {replay.capacity} slots (blue, a ring)", fontsize=9)
    fig.tight_layout()
    return fig


def sampling_shares(demo_episodes: Sequence[Any], agent_episodes: Sequence[Any], *, alpha: float, eps_demo: float,
                    td_sq_demo: float = 0.01, td_sq_agent: float = 0.01, eps: float = 1e-6, batches: int = 200,
                    batch_size: int = 64, seed: int = 0, demo_fraction: float = 0.0) -> dict[str, float]:
    """How often a ``PrioritizedReplay`` with these episodes samples a demo transition.

    Every transition gets the paper's priority p_i = delta_i^2 + eps (+ eps_D for demos) (the gradient term set
    to 0), computed by ``losses.priorities``, with delta_i^2 drawn from an exponential distribution of mean
    ``td_sq_demo`` or ``td_sq_agent`` (``default_rng(seed)``). Returns the measured demo share over
    ``batches`` batches, the exact share, and the share under uniform sampling. ``demo_fraction`` 0 is the paper's
    single sum tree (exact share sum_demo p^alpha / sum p^alpha); f > 0 draws ``round(f B)`` rows of each batch from
    the demo region (``ReplayConfig.demo_fraction``; exact share ``round(f B) / B``).
    """
    import torch

    from ddpgfd_core.algo import losses
    from ddpgfd_core.algo.replay import PrioritizedReplay

    if not (isinstance(alpha, (int, float)) and 0.0 <= alpha <= 1.0):
        raise ValueError(f"alpha={alpha!r} is not allowed; use a number in [0, 1].")
    for name, value in (("eps_demo", eps_demo), ("td_sq_demo", td_sq_demo), ("td_sq_agent", td_sq_agent)):
        if not (isinstance(value, (int, float)) and 0.0 <= value < float("inf")):
            raise ValueError(f"{name}={value!r} is not allowed; use a number >= 0.")
    if not eps > 0:
        raise ValueError(f"eps={eps!r} is not allowed; use a number > 0.")
    check_int("seed", seed, 0)
    check_int("batches", batches, 1)
    check_int("batch_size", batch_size, 1)
    if not (isinstance(demo_fraction, (int, float)) and 0.0 <= demo_fraction <= 1.0):
        raise ValueError(f"demo_fraction={demo_fraction!r} is not allowed; use a number in [0, 1].")
    rng = np.random.default_rng(seed)
    capacity = sum(len(e) + 1 for e in agent_episodes)
    replay = PrioritizedReplay(capacity, 0.98, np.random.default_rng([seed, 1]), obs_keys=("state",), n_step=1,
                               alpha=alpha, demo_reward="env", demo_fraction=demo_fraction)
    replay.add_demos(list(demo_episodes))
    for e in agent_episodes:
        replay.add_episode(e)
    idx = np.flatnonzero(replay.data["valid"])
    is_demo = replay.data["is_demo"][idx]
    td_sq = np.where(is_demo, rng.exponential(td_sq_demo, idx.size), rng.exponential(td_sq_agent, idx.size))
    p = losses.priorities(torch.from_numpy(np.sqrt(td_sq)), torch.zeros(idx.size), torch.zeros(idx.size),
                          torch.from_numpy(is_demo), lambda_n=0.0, lambda_grad=0.0, eps=eps, eps_demo=eps_demo)
    replay.update_priorities(idx, p.numpy())
    sampled = np.concatenate([replay.sample(batch_size).is_demo.numpy() for _ in range(batches)])
    pa = p.numpy() ** alpha
    exact = replay.demo_rows(batch_size) / batch_size if demo_fraction > 0 else pa[is_demo].sum() / pa.sum()
    return {"measured": float(sampled.mean()), "exact": float(exact),
            "uniform": float(is_demo.mean()), "demo_transitions": int(is_demo.sum()),
            "agent_transitions": int((~is_demo).sum())}


def plot_sampling_shares(demo_episodes: Sequence[Any], agent_episodes: Sequence[Any],
                         alphas: Sequence[float] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0),
                         eps_demos: Sequence[float] = (0.0, 0.01, 0.1, 1.0), td_sq: float = 0.01, batches: int = 50,
                         seed: int = 0):
    """Demo share of sampled transitions against alpha, one line per eps_D (measured: dots; exact: lines)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.2, 3.4))
    uniform = None
    for eps_d in eps_demos:
        rows = [sampling_shares(demo_episodes, agent_episodes, alpha=a, eps_demo=eps_d, td_sq_demo=td_sq,
                                td_sq_agent=td_sq, batches=batches, seed=seed)
                for a in alphas]
        line, = ax.plot(alphas, [r["exact"] for r in rows], label=f"eps_D = {eps_d:g}")
        ax.plot(alphas, [r["measured"] for r in rows], "o", color=line.get_color(), ms=4)
        uniform = rows[0]["uniform"]
    ax.axhline(uniform, color="k", ls=":", lw=1, label=f"uniform ({uniform:.2f})")
    ax.set(xlabel="alpha", ylabel="demo share of sampled transitions", ylim=(0, 1.02),
           title=f"mean delta^2 = {td_sq:g} for every transition; lines exact, dots {batches} batches of 64, seed {seed}")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------------------------- exercises
def importance_weights(probabilities: Sequence[float], n: int, beta: float) -> np.ndarray:
    """w_i = (N P(i))^-beta divided by the largest w_j of the batch, for the sampled transitions' probabilities
    P(i) (B,) in a buffer of ``n`` transitions (the weights of ``PrioritizedReplay.sample``). Exercise 4's
    reference."""
    w = (n * np.asarray(probabilities, np.float64)) ** (-float(beta))
    return w / w.max()


def n_step_target(rewards: Sequence[float], t: int, n: int, gamma: float) -> tuple[float, float]:
    """The n-step part of the label of step ``t`` of an episode with these rewards (T,) that ended by time limit:
    (R, d) with k = min(n, T - t), R = sum_{j<k} gamma^j r_{t+j}, d = gamma^k (the bootstrap from s_{t+k}; not
    terminal). What ``PrioritizedReplay.get`` puts in ``reward_n`` and ``discount_n``. Exercise 5's reference."""
    k = min(int(n), len(rewards) - int(t))
    if k < 1:
        raise ValueError(f"t={t!r} is not a step of an episode of {len(rewards)} steps.")
    r = np.asarray(rewards, np.float64)[t:t + k]
    return float((r * gamma ** np.arange(k)).sum()), float(gamma**k)


def sampling_probabilities(priorities: Sequence[float], alpha: float) -> np.ndarray:
    """P(i) = p_i^alpha / sum_k p_k^alpha (the paper's sampling rule); the reference for exercise 1."""
    p = np.asarray(priorities, float) ** alpha
    return p / p.sum()


def check_demo_share(eps_demo: float | None, demo_episodes: Sequence[Any], agent_episodes: Sequence[Any],
                     alpha: float = 0.8, target: float = 0.5, tolerance: float = 0.05, seed: int = 0) -> bool | None:
    """Exercise 2: does ``eps_demo`` make demos ``target`` of the sampled transitions (exactly)?"""
    if eps_demo is None:
        print("No answer yet: replace None with your eps_D and run the cell again.")
        return None
    share = sampling_shares(demo_episodes, agent_episodes, alpha=alpha, eps_demo=float(eps_demo), batches=1,
                            seed=seed)["exact"]
    return verdict(abs(share - target) <= tolerance, f"eps_D = {eps_demo:g} gives a demo share of {share:.3f}.",
                   f"eps_D = {eps_demo:g} gives a demo share of {share:.3f}, not {target:g} +- {tolerance:g}.")


def _probability_cases() -> list[tuple]:
    rng = np.random.default_rng(3)
    cases = [([1, 2, 3, 4], 0.5), ([0.36, 0.32, 0.10, 0.11], 1.0), ([5, 5], 0.8), ([1e-6, 1.0], 0.0)]
    return cases + [(rng.exponential(1.0, int(m)).tolist(), float(a))
                    for m, a in zip(rng.integers(1, 40, 4), rng.random(4))]


check_probabilities = FunctionCheck(
    sampling_probabilities, _probability_cases, "my_probabilities",
    doc="Exercise 1: ``fn(priorities, alpha)`` -> P(i) against ``sampling_probabilities`` on hidden cases.",
    hint="raise every priority to the power alpha first, then divide by the sum of those "
         "powers (not by the sum of the priorities); alpha = 0 must give uniform sampling.")


def _weight_cases() -> list[tuple]:
    rng = np.random.default_rng(4)
    cases = [([0.25, 0.25], 4, 1.0), ([0.5, 0.1, 0.01], 20, 0.4), ([0.3], 3, 0.7), ([0.2, 0.05], 8, 0.0)]
    for _ in range(4):
        b = int(rng.integers(2, 64))
        cases.append((rng.dirichlet(np.ones(200))[:b].tolist(), 200, float(rng.random())))
    return cases


check_importance_weights = FunctionCheck(
    importance_weights, _weight_cases, "my_importance_weights",
    doc="Exercise 4: ``fn(probabilities, n, beta)`` -> normalised importance weights, on hidden cases.",
    hint="a transition sampled more often than uniform (N P(i) > 1) must get a weight below "
         "the others; the batch's largest weight is 1 after normalising; beta = 0 gives "
         "weights of 1.")


def _n_step_cases() -> list[tuple]:
    rng = np.random.default_rng(5)
    cases = [([0, 0, 1, 1], 0, 2, 0.9), ([0, 0, 1, 1], 2, 10, 0.9), ([1] * 50, 49, 10, 0.98), ([0, 1], 0, 1, 0.5)]
    for _ in range(6):
        t_len = int(rng.integers(5, 60))
        cases.append((rng.integers(0, 2, t_len).tolist(), int(rng.integers(0, t_len)), int(rng.integers(1, 12)),
                      float(rng.uniform(0.9, 0.999))))
    return cases


check_n_step_target = FunctionCheck(
    n_step_target, _n_step_cases, "my_n_step_target",
    doc="Exercise 5: ``fn(rewards, t, n, gamma)`` -> (R, d) against :func:`n_step_target` on hidden cases.",
    hint="near the end of an episode fewer than n rewards are left: the window has "
         "k = min(n, T - t) steps, and the bootstrap from s_(t+k) is discounted by gamma "
         "to the number of rewards summed, k (Rainbow-DDPG's code used k - 1).")


def sum_tree_array(leaves: Sequence[float]) -> np.ndarray:
    """The library's sum tree over ``leaves`` as one array (the reference of exercise 7): ``SumTree.tree`` after
    setting every leaf, node 1 the root, node i's children 2i and 2i + 1, leaf j at node size + j, where size is the
    number of leaves rounded up to a power of two (the extra leaves hold 0; node 0 is unused and 0)."""
    from ddpgfd_core.algo.replay import SumTree

    values = np.asarray(leaves, np.float64)
    tree = SumTree(len(values))
    tree.update(np.arange(len(values)), values)
    return tree.tree.copy()


def sum_tree_find(tree: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``SumTree.find`` on a tree array laid out as :func:`sum_tree_array` (the reference of exercise 8): the leaf
    index j of each u in [0, total), the j with sum(leaves[:j]) <= u < sum(leaves[:j + 1])."""
    from ddpgfd_core.algo.replay import SumTree

    tree = np.asarray(tree, np.float64)
    size = len(tree) // 2
    found = SumTree(size)
    found.update(np.arange(size), tree[size:])
    return found.find(np.asarray(u, np.float64))


def _sum_tree_leaves() -> list[np.ndarray]:
    rng = np.random.default_rng(8)
    fixed = [np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.5]), np.array([3.0, 1.0, 2.0]), np.array([0.0, 2.0, 0.0, 3.0])]
    drawn = [np.where(rng.random(n) < 0.2, 0.0, rng.exponential(1.0, n)) + (np.arange(n) == 0) for n in (5, 8, 13, 100)]
    return fixed + drawn


check_sum_tree = FunctionCheck(
    sum_tree_array, lambda: [(leaves,) for leaves in _sum_tree_leaves()], "my_sum_tree",
    doc="Exercise 7: ``fn(leaves)`` -> the sum tree as one array in the library's layout, on hidden leaves.",
    hint="the array has 2 * size entries, size the leaf count rounded up to a power of two; fill the leaves at "
         "size + j, then every node i from size - 1 down to 1 as tree[2i] + tree[2i + 1].")


def _find_cases() -> list[tuple]:
    rng = np.random.default_rng(9)
    cases = []
    for leaves in _sum_tree_leaves():
        tree = sum_tree_array(leaves)
        cases.append((tree, rng.uniform(0.0, tree[1], 32)))
    return cases


check_sum_tree_find = FunctionCheck(
    sum_tree_find, _find_cases, "my_find",
    doc="Exercise 8: ``fn(tree, u)`` -> the leaf of each u, walking the tree from the root, on hidden trees.",
    hint="start at node 1; at each level compare u with the left child's sum: smaller, go left; otherwise subtract "
         "the left sum from u and go right; stop at a leaf (node >= size) and return node - size.")


def plot_share_history(runs: Sequence[tuple[int, str, Mapping[str, float]]]):
    """The widget's figure: the exact and measured demo share of every run kept (last run on top, bold)."""
    import matplotlib.pyplot as plt

    n = len(runs)
    fig, ax = plt.subplots(figsize=(7.6, 1.4 + 0.42 * n))
    for i, (number, _, shares) in enumerate(runs):
        y, fade = n - 1 - i, 1.0 if i == n - 1 else 0.45
        ax.barh(y + 0.18, shares["exact"], height=0.34, color="tab:orange", alpha=fade,
                label="exact P(demo)" if i == n - 1 else None)
        ax.barh(y - 0.18, shares["measured"], height=0.34, color="tab:blue", alpha=fade,
                label="measured (200 batches)" if i == n - 1 else None)
    ax.axvline(runs[-1][2]["uniform"], color="0.4", ls="--", lw=1, label="uniform sampling")
    ax.set_yticks(range(n), [label for _, label, _ in reversed(runs)], fontsize=8)
    ax.set(xlim=(0, 1), ylim=(-0.6, n - 0.4), xlabel="share of sampled transitions that are demo transitions")
    ax.set_title("each press adds a pair of bars; the latest is drawn bold", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    return fig


def sampling_widget(demo_episodes: Sequence[Any], agent_episodes: Sequence[Any]) -> Any:
    """The chapter's widget: how often demo transitions are sampled, for your alpha, eps_D and TD-error sizes; each press adds
    a pair of bars, earlier ones stay, faded."""
    import ipywidgets as W
    from IPython.display import display

    from ddpgfd_core.book.widgets import STYLE, RunHistory, defaults, float_box, int_box, manual

    controls = dict(
        alpha=W.FloatSlider(value=0.8, min=0.0, max=1.0, step=0.05, description="alpha", style=STYLE),
        eps_demo=float_box(0.1, "eps_D (demo bonus)"), td_sq_demo=float_box(0.01, "mean delta^2, demos"),
        td_sq_agent=float_box(0.01, "mean delta^2, agent"), seed=int_box(0, "seed"),
    )
    history = RunHistory(defaults(controls))

    def run(alpha: float, eps_demo: float, td_sq_demo: float, td_sq_agent: float, seed: int) -> dict[str, float]:
        import matplotlib.pyplot as plt

        shares = sampling_shares(demo_episodes, agent_episodes, alpha=alpha, eps_demo=eps_demo,
                                      td_sq_demo=td_sq_demo, td_sq_agent=td_sq_agent, seed=seed)
        number = history.add(dict(alpha=alpha, eps_demo=eps_demo, td_sq_demo=td_sq_demo, td_sq_agent=td_sq_agent,
                                  seed=seed), shares)
        fig = plot_share_history(history.labelled())
        display(fig)
        plt.close(fig)
        print(f"run {number}: demo share exact {shares['exact']:.3f}, measured {shares['measured']:.3f} "
              f"(uniform {shares['uniform']:.3f})")
        return shares

    return manual(run, "Sample", history, "Clear bars", **controls)

__all__ = ["plot_share_history", "sampling_widget", "check_demo_share", "sampling_probabilities", "check_importance_weights", "check_n_step_target", "check_probabilities", "check_sum_tree", "check_sum_tree_find", "importance_weights", "sum_tree_array", "sum_tree_find",
           "n_step_target", "plot_buffer_layout", "plot_demo_timeline", "plot_sampling_shares", 
           "sampling_shares"]
