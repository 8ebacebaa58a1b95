"""Chapter 02 (``notebooks/02_ddpg_basics.ipynb``): plain DDPG on PointReach, its Q-map and exploration noise, and the
chapter's exercise checkers (one of them a silent bug to find)."""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck
from ddpgfd_core.book.figures import policy_and_q
from ddpgfd_core.book.runtime import POINT_REACH, RunResult, by_size, check_int, run_config
from ddpgfd_core.config import AgentConfig
from ddpgfd_core.presets import make_config


def ddpg_config(*, lr_actor: float = 1e-3, lr_critic: float = 1e-3, tau: float = 0.01, noise_sigma: float = 0.2,
                steps: int | None = None, seed: int = 0, exploration: str = "gaussian") -> Any:
    """Chapter 02's run: plain DDPG (``make_config("ddpg")``) on PointReach with a 0.2 goal radius, no demos."""
    steps = steps if steps is not None else by_size(1500, 8000)
    check_int("steps", steps, 1)
    return make_config("ddpg", **POINT_REACH, steps=steps, seed=seed, lr_actor=lr_actor, lr_critic=lr_critic,
                       tau=tau, noise_sigma=noise_sigma, exploration=exploration, learning_starts=500,
                       eval_every=max(steps // 10, 100))


def train_ddpg(*, lr_actor: float = 1e-3, lr_critic: float = 1e-3, tau: float = 0.01, noise_sigma: float = 0.2,
               steps: int | None = None, seed: int = 0, live: Callable[[RunResult], None] | None = None) -> RunResult:
    """Train chapter 02's DDPG run (see :func:`ddpg_config`); ``steps`` defaults to the run size."""
    return run_config(ddpg_config(lr_actor=lr_actor, lr_critic=lr_critic, tau=tau, noise_sigma=noise_sigma,
                                  steps=steps, seed=seed), live)


def q_value_map(agent: Any, goal: Sequence[float], n: int = 41) -> tuple[np.ndarray, np.ndarray]:
    """Q1(s, pi(s)) of a PointReach agent over an n x n grid of positions for one goal: (xs (n,), Q (n, n) [y, x]).

    The states go through the agent's input normaliser first (``agent.normalize``), as in training and acting."""
    xs = np.linspace(-1.0, 1.0, n, dtype=np.float32)
    px, py = np.meshgrid(xs, xs)
    state = np.stack([px.ravel(), py.ravel(), np.full(n * n, goal[0]), np.full(n * n, goal[1])], 1).astype(np.float32)
    _, q = policy_and_q(agent, state)
    return xs, q.reshape(n, n)


def plot_q_map(agent: Any, goal: Sequence[float] = (0.5, 0.5), threshold: float = 0.2, gamma: float = 0.98,
               arrows: bool = True):
    """The critic's Q1(s, pi(s)) over the arena for one goal, with the actor's moves as arrows."""
    import matplotlib.pyplot as plt

    xs, q = q_value_map(agent, goal)
    fig, ax = plt.subplots(figsize=(4.6, 3.8))
    im = ax.imshow(q, origin="lower", extent=(-1, 1, -1, 1), cmap="viridis")
    fig.colorbar(im, ax=ax, label="Q1(s, pi(s))")
    ax.add_patch(plt.Circle(goal, threshold, fill=False, color="w", lw=1.5))
    if arrows:
        g = np.linspace(-0.9, 0.9, 10, dtype=np.float32)
        gx, gy = np.meshgrid(g, g)
        s = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, goal[0]), np.full(gx.size, goal[1])], 1)
        a, _ = policy_and_q(agent, s)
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
    from ddpgfd_core.algo.agent import Agent, AgentSpec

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


# ----------------------------------------------------------------------------------------------- exercises
def suspect_critic_loss(q: np.ndarray, reward: np.ndarray, done: np.ndarray, q_next: np.ndarray,
                        gamma: float) -> float:
    """Eq. 3 with the labels of Eq. 4, for one critic, as a first DDPG implementation might write it.

    ``q`` = Q(s_i, a_i) and ``q_next`` = Q'(s_{i+1}, mu'(s_{i+1})) come straight from critic networks, shape (B, 1);
    ``reward`` and ``done`` (1 = terminal) come from the replay buffer, shape (B,). Meant to return
    (1/B) sum_i (y_i - Q_i)^2 with y_i = r_i + gamma (1 - done_i) Q'_i. It runs on every batch and returns a
    plausible number, and it has a bug (chapter 02's exercise 4)."""
    y = reward + gamma * (1.0 - done) * q_next
    return float(((q - y) ** 2).mean())


def one_critic_loss(q: np.ndarray, reward: np.ndarray, done: np.ndarray, q_next: np.ndarray, gamma: float) -> float:
    """What :func:`suspect_critic_loss` is meant to compute (the reference of exercise 4)."""
    q, q_next = np.asarray(q, float).reshape(-1), np.asarray(q_next, float).reshape(-1)
    y = np.asarray(reward, float) + gamma * (1.0 - np.asarray(done, float)) * q_next
    return float(((q - y) ** 2).mean())


def _critic_loss_cases(seed: int = 0) -> list[tuple]:
    rng = np.random.default_rng(seed)
    cases = []
    for b in (1, 2, 5, 64, 64):
        cases.append((rng.uniform(0, 50, (b, 1)), rng.integers(0, 2, b).astype(float),
                      (rng.random(b) < 0.1).astype(float), rng.uniform(0, 50, (b, 1)), float(rng.uniform(0.9, 0.999))))
    return cases


check_critic_loss_fix = FunctionCheck(
    one_critic_loss, _critic_loss_cases, "my_critic_loss",
    doc="Exercise 4: the reader's fixed ``fn(q, reward, done, q_next, gamma)`` on hidden batches of 1 to 64.",
    hint="print the shape of every intermediate array of suspect_critic_loss on a batch of 3 (a batch of 1 cannot "
         "show the bug).")


def td_target_numpy(reward: np.ndarray, discount: np.ndarray, next_q: np.ndarray,
                    clip: tuple[float, float] | None) -> np.ndarray:
    """``losses.td_target`` on NumPy arrays (the reference of exercise 6): reward (B,), discount (B,) = gamma times
    (1 - terminal), next_q (K, B) from K target critics, an optional (low, high) clip -> the labels y (B,)."""
    import torch

    from ddpgfd_core.algo import losses

    y = losses.td_target(torch.as_tensor(np.asarray(reward, np.float64)), torch.as_tensor(np.asarray(discount, np.float64)),
                         torch.as_tensor(np.asarray(next_q, np.float64)), clip)
    return y.numpy()


def _td_target_cases() -> list[tuple]:
    rng = np.random.default_rng(6)
    cases: list[tuple] = [(np.array([0.0]), np.array([0.98]), np.array([[3.0], [2.5]]), None)]
    for b, k, clip in ((3, 1, None), (5, 2, (0.0, 50.0)), (64, 2, (0.0, 50.0)), (16, 2, None), (8, 1, (0.0, 10.0))):
        done = rng.random(b) < 0.2
        cases.append((rng.integers(0, 2, b).astype(float), np.where(done, 0.0, 0.98),
                      rng.uniform(-5.0, 60.0, (k, b)), clip))
    return cases


check_td_target = FunctionCheck(
    td_target_numpy, _td_target_cases, "my_td_target",
    doc="Exercise 6: ``fn(reward, discount, next_q, clip)`` -> the labels of Eq. 4 with K target critics, against "
        "``losses.td_target`` on hidden batches.",
    hint="take the smallest of the K target values for each transition (axis 0), not of the whole batch; clip only "
         "when clip is not None.")


def critic_step_autograd(w: np.ndarray, features: np.ndarray, y: np.ndarray, lr: float) -> np.ndarray:
    """One gradient-descent step of a linear critic Q_i = features_i . w on Eq. 3's loss (1/B) sum (y_i - Q_i)^2,
    the gradient taken by torch's autograd (the reference of exercise 7): the new weights."""
    import torch

    weights = torch.tensor(np.asarray(w, np.float64), requires_grad=True)
    loss = ((torch.as_tensor(np.asarray(features, np.float64)) @ weights - torch.as_tensor(np.asarray(y, np.float64))) ** 2).mean()
    loss.backward()
    return (weights - lr * weights.grad).detach().numpy()


def _critic_step_cases() -> list[tuple]:
    rng = np.random.default_rng(7)
    return [(rng.normal(size=d), rng.normal(size=(b, d)), rng.uniform(0, 2, b), float(lr))
            for b, d, lr in ((1, 2, 0.1), (4, 3, 0.05), (32, 6, 0.01), (64, 6, 0.001), (7, 1, 0.5))]


check_critic_step = FunctionCheck(
    critic_step_autograd, _critic_step_cases, "my_critic_step",
    doc="Exercise 7: ``fn(w, features, y, lr)`` -> the weights after one gradient step on Eq. 3, against autograd.",
    hint="the gradient of the mean of (features @ w - y)^2 is (2 / B) features^T (features @ w - y); step against it.")


def _exercise_label() -> float:
    import torch

    from ddpgfd_core.algo import losses

    return float(losses.td_target(torch.tensor([0.0]), torch.tensor([0.98]), torch.tensor([[3.0], [2.5]]), None))


check_td_label = AnswerCheck(
    _exercise_label, doc="Exercise 1: the label y of one transition with two target critics.",
    hint="Eq. 4 with twin critics: which of the two target values does the library use?",
    explain="the smaller target keeps the label from inheriting one critic's over-estimate.")
check_target_half_life = AnswerCheck(
    lambda: int(np.ceil(np.log(0.5) / np.log(1 - 0.005))),
    doc="Exercise 2: the smallest number of updates k with (1 - tau)^k < 0.5 at tau = 0.005.",
    hint="after k updates (1 - tau)^k of the initial weights are left; solve for k and round up.",
    explain="a target network averages roughly the last 1/tau updates of the online one.")


# ------------------------------------------------------------------------------- exercise 8: the training loop
LOOP_STEPS = (1500, 8000)
"""Env steps the reader's training loop gets (quick, class sizes): chapter 02's own run."""
LOOP_SUCCESS = 0.7
"""What the reader's loop must reach at the class size on 20 deterministic evaluation episodes (the library's
``Trainer`` on the same configuration and budget: ``loop_reference``)."""


class _CountingEnv:
    """The env as the reader's loop sees it, counting its steps (the checker holds the loop to its budget)."""

    def __init__(self, env: Any) -> None:
        self._env, self.steps = env, 0

    def step(self, action: Any) -> Any:
        self.steps += 1
        return self._env.step(action)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)


def check_training_loop(fn: Callable[..., Any] | None, seed: int = 0, steps: int | None = None) -> bool | None:
    """Exercise 8: run the reader's ``fn(env, agent, replay, recorder, steps, seed)`` on the fresh parts of chapter
    02's DDPG run (``build_run(ddpg_config(...))``, an ``EpisodeRecorder`` of the buffer's keys), then evaluate the agent it trained on 20 deterministic episodes; it passes when it took
    exactly ``steps`` env steps, updated the agent at least once per 4 steps after the first 500, and (at the class
    size, ``steps`` left at the run size) reached ``LOOP_SUCCESS``."""
    from ddpgfd_core.book.checks import library_origin, verdict
    from ddpgfd_core.envs.episode import EpisodeRecorder
    from ddpgfd_core.run.build import build_run
    from ddpgfd_core.run.evaluation import evaluate_agent

    if fn is None:
        print("No answer yet: define my_train and pass it here.")
        return None
    origin = library_origin(fn)
    if origin is not None:
        return verdict(False, "", f"my_train is the library's own {origin}; write your own loop and pass that.")
    config = ddpg_config(steps=steps if steps is not None else by_size(*LOOP_STEPS), seed=seed)
    parts, steps = build_run(config), config.train.steps
    env = _CountingEnv(parts.env)
    try:
        fn(env, parts.agent, parts.replay, EpisodeRecorder(parts.replay.store_keys), steps, seed)
    except Exception as exc:  # noqa: BLE001 - the reader's code may raise anything
        return verdict(False, "", f"my_train raised {type(exc).__name__}: {exc}.")
    if env.steps != steps:
        return verdict(False, "", f"my_train took {env.steps} env steps; the budget is steps={steps}.")
    if parts.agent.updates < (steps - 500) // 4:
        return verdict(False, "", f"the agent was updated {parts.agent.updates} times in {steps} steps: call "
                                  f"agent.learn_step(replay, batch_size, beta) every other step once the buffer "
                                  f"holds a few hundred transitions.")
    result = evaluate_agent(parts.agent, parts.eval_env, 20, seed)
    parts.env.close()
    parts.eval_env.close()
    need = LOOP_SUCCESS if steps >= LOOP_STEPS[1] else 0.0
    return verdict(result["success_rate"] >= need,
                   f"your loop trained DDPG to {100 * result['success_rate']:.0f} % on 20 evaluation episodes.",
                   f"{100 * result['success_rate']:.0f} % on 20 evaluation episodes, below {100 * need:.0f} %: are "
                   f"finished episodes stored (and given to agent.observe) before the updates use them, and does "
                   f"the loop act with explore=True?")


def ddpg_widget() -> Any:
    """The chapter's widget: train plain DDPG on PointReach with your learning rates, tau and exploration noise; each press
    adds a curve, earlier ones stay, faded."""
    from ddpgfd_core.book.widgets import RunHistory, defaults, float_box, int_box, manual, run_line, train_live

    keys = ("success_rate", "q_mean", "critic_loss")
    controls = dict(
        lr_actor=float_box(1e-3, "actor learning rate"), lr_critic=float_box(1e-3, "critic learning rate"),
        tau=float_box(0.01, "tau (target update rate)"), noise_sigma=float_box(0.2, "exploration noise sigma"),
        steps=int_box(by_size(1500, 8000), "env steps"), seed=int_box(0, "seed"),
    )
    history = RunHistory(defaults(controls))

    def run(lr_actor: float, lr_critic: float, tau: float, noise_sigma: float, steps: int, seed: int) -> RunResult:
        settings = dict(lr_actor=lr_actor, lr_critic=lr_critic, tau=tau, noise_sigma=noise_sigma, steps=steps,
                        seed=seed)
        config = ddpg_config(lr_actor=lr_actor, lr_critic=lr_critic, tau=tau, noise_sigma=noise_sigma,
                                  steps=steps, seed=seed)  # checks every value first
        number, result = train_live(lambda live: run_config(config, live=live), keys, "DDPG on PointReach", history,
                                    settings)
        plot_q_map(result.trainer.agent, goal=(0.5, 0.5))
        print(run_line(number, result, history))
        return result

    return manual(run, "Train", history, "Clear curves", **controls)

__all__ = ["ddpg_widget", "check_critic_step", "check_training_loop", "LOOP_STEPS", "LOOP_SUCCESS", "check_target_half_life", "check_td_label", "check_td_target", "check_critic_loss_fix", "critic_step_autograd", "td_target_numpy", "one_critic_loss", "suspect_critic_loss", "ddpg_config", "exploration_noise", "plot_noise", "plot_q_map", "q_value_map",
           "train_ddpg"]
