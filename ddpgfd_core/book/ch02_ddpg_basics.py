"""Chapter 02 (``notebooks/02_ddpg_basics.ipynb``): plain DDPG on PointReach, its Q-map and exploration noise."""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from ddpgfd_core.book.runtime import POINT_REACH, RunResult, by_size, check_int, run_config
from ddpgfd_core.config import AgentConfig, make_config


def ddpg_config(lr_actor: float = 1e-3, lr_critic: float = 1e-3, tau: float = 0.01, noise_sigma: float = 0.2,
                steps: int | None = None, seed: int = 0, exploration: str = "gaussian") -> Any:
    """Chapter 02's run: plain DDPG (``make_config("ddpg")``) on PointReach with a 0.2 goal radius, no demos."""
    steps = steps if steps is not None else by_size(1500, 8000)
    check_int("steps", steps, 1)
    return make_config("ddpg", **POINT_REACH, steps=steps, seed=seed, lr_actor=lr_actor, lr_critic=lr_critic,
                       tau=tau, noise_sigma=noise_sigma, exploration=exploration, learning_starts=500,
                       eval_every=max(steps // 10, 100))


def train_ddpg(lr_actor: float = 1e-3, lr_critic: float = 1e-3, tau: float = 0.01, noise_sigma: float = 0.2,
               steps: int | None = None, seed: int = 0, live: Callable[[RunResult], None] | None = None) -> RunResult:
    """Train chapter 02's DDPG run (see :func:`ddpg_config`); ``steps`` defaults to the run size."""
    return run_config(ddpg_config(lr_actor, lr_critic, tau, noise_sigma, steps, seed), live)


def q_value_map(agent: Any, goal: Sequence[float], n: int = 41) -> tuple[np.ndarray, np.ndarray]:
    """Q1(s, pi(s)) of a PointReach agent over an n x n grid of positions for one goal: (xs (n,), Q (n, n) [y, x])."""
    import torch

    xs = np.linspace(-1.0, 1.0, n, dtype=np.float32)
    px, py = np.meshgrid(xs, xs)
    state = np.stack([px.ravel(), py.ravel(), np.full(n * n, goal[0]), np.full(n * n, goal[1])], 1).astype(np.float32)
    with torch.no_grad():
        s = torch.from_numpy(state)
        action = agent.actor({"state": s})[0]
        q = agent.critic(s, action)[0]
    return xs, q.numpy().reshape(n, n)


def plot_q_map(agent: Any, goal: Sequence[float] = (0.5, 0.5), threshold: float = 0.2, gamma: float = 0.98,
               arrows: bool = True):
    """The critic's Q1(s, pi(s)) over the arena for one goal, with the actor's moves as arrows."""
    import matplotlib.pyplot as plt
    import torch

    xs, q = q_value_map(agent, goal)
    fig, ax = plt.subplots(figsize=(4.6, 3.8))
    im = ax.imshow(q, origin="lower", extent=(-1, 1, -1, 1), cmap="viridis")
    fig.colorbar(im, ax=ax, label="Q1(s, pi(s))")
    ax.add_patch(plt.Circle(goal, threshold, fill=False, color="w", lw=1.5))
    if arrows:
        g = np.linspace(-0.9, 0.9, 10, dtype=np.float32)
        gx, gy = np.meshgrid(g, g)
        s = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, goal[0]), np.full(gx.size, goal[1])], 1)
        with torch.no_grad():
            a = agent.actor({"state": torch.from_numpy(s.astype(np.float32))})[0].numpy()
        ax.quiver(gx.ravel(), gy.ravel(), a[:, 0], a[:, 1], color="w", alpha=0.7, scale=25)
    ax.set(title=f"critic for goal {tuple(goal)} (white circle)\nfeasible max 1/(1-gamma) = {1 / (1 - gamma):.0f}",
           xlabel="x", ylabel="y")
    ax.grid(False)
    fig.tight_layout()
    return fig


def exploration_noise(kind: str = "gaussian", sigma: float = 0.2, theta: float = 0.15, steps: int = 200,
                      seed: int = 0) -> np.ndarray:
    """The noise ``Agent.act(obs, explore=True)`` adds, (steps, 2): explored minus deterministic action.

    Uses a real PointReach agent (untrained actor) from ``seed`` and one fixed observation; actions are clipped to
    [-1, 1], as the agent does.
    """
    from ddpgfd_core.agent import Agent, AgentSpec

    cfg = AgentConfig(actor_hidden=(16,), critic_hidden=(16,), exploration=kind, noise_sigma=sigma, ou_theta=theta)
    agent = Agent(cfg, AgentSpec(action_dim=2, state_dim=4, obs_dim=2, pixels=False), seed)
    obs = {"state": np.zeros(4, np.float32)}
    base = agent.act(obs, explore=False)
    agent.reset_noise()
    return np.stack([agent.act(obs, explore=True) - base for _ in range(steps)])


def plot_noise(traces: dict[str, np.ndarray], title: str = ""):
    """First action dimension of each noise trace (steps, A) against time, and its autocorrelation."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 2.9))
    for name, x in traces.items():
        axes[0].plot(x[:, 0], lw=1, label=name)
        z = x[:, 0] - x[:, 0].mean()
        lags = np.arange(0, 30)
        ac = [1.0] + [float(np.dot(z[:-k], z[k:]) / np.dot(z, z)) for k in lags[1:]]
        axes[1].plot(lags, ac, marker="o", ms=3, label=name)
    axes[0].set(xlabel="step", ylabel="noise on action 1", title=title or "exploration noise added to the action")
    axes[1].set(xlabel="lag (steps)", ylabel="autocorrelation", title="how long the noise keeps its direction")
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    return fig


__all__ = ["ddpg_config", "exploration_noise", "plot_noise", "plot_q_map", "q_value_map", "train_ddpg"]
