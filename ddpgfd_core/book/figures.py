"""Pictures shared by the chapters: the people's camera, frame strips, a scripted demo with its stages, a learned
policy's episode as an animation a reader can play, one run's metric curves."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ddpgfd_core.book.runtime import RunResult
from ddpgfd_core.run.demos import FunctionPolicy, make_env, record_episode


TASK_TITLES = {"pick_and_place": "pick-and-place", "stack": "stack blocks", "irregular": "irregular objects"}


def people_camera() -> Any:
    """The camera of the book's pictures: closer to the table than the agent's camera (same angles)."""
    from ddpgfd_core.envs.sim import CameraSpec

    return CameraSpec(target=(0.58, 0.0, 0.1), distance=0.6)


def frame_strip(frames: Sequence[np.ndarray], labels: Sequence[str] | None = None, title: str | None = None,
                width: float = 2.3, per_row: int = 4):
    """Frames (each H x W x 3 uint8) side by side, ``per_row`` to a row, each ``width`` inches wide with its label;
    returns the figure."""
    import matplotlib.pyplot as plt

    if not frames:
        raise ValueError("frame_strip needs at least one frame.")
    n = len(frames)
    cols = max(1, min(int(per_row), n))
    rows = -(-n // cols)
    h, w = frames[0].shape[:2]
    label_room = 0.3 if labels is not None else 0.0
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, rows * (width * h / w + label_room) + (0.35 if title else 0.0)),
                             squeeze=False)
    for i, ax in enumerate(axes.flat):
        ax.axis("off")
        if i >= n:
            continue
        ax.imshow(frames[i])
        if labels is not None:
            ax.set_title(labels[i], fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


class StageLog:
    """Wraps a scripted demonstrator and remembers its stage at every step (the stage that chose the action).

    Use it wherever a policy with ``reset()`` and ``act(obs)`` is expected, e.g. ``demos.record_episode``.
    """

    def __init__(self, demonstrator: Any) -> None:
        self.demonstrator = demonstrator
        self.stages: list[str] = []

    def reset(self) -> None:
        self.demonstrator.reset()
        self.stages = []

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.stages.append(self.demonstrator.stage.value)
        return self.demonstrator.act(obs)


def demo_with_stages(task: str = "pick_and_place", action_dims: int = 5, seed: int = 0) -> tuple[Any, list[str]]:
    """One scripted demo from ``reset(seed=seed)``: the ``Episode`` and the demonstrator's stage at each step."""
    from ddpgfd_core.envs.demonstrators import make_demonstrator

    env = make_env({"task": task, "action_dims": action_dims})
    try:
        log = StageLog(make_demonstrator(env))
        episode = record_episode(env, log, seed)
    finally:
        env.close()
    return episode, log.stages


def stage_starts(stages: Sequence[str]) -> list[tuple[int, str]]:
    """(first step, stage) for every run of equal stages, in order."""
    return [(t, s) for t, s in enumerate(stages) if t == 0 or stages[t - 1] != s]


def render_steps(task: str, action_dims: int, *, seed: int, actions: np.ndarray, steps: Sequence[int],
                 size: tuple[int, int] = (240, 180)) -> list[np.ndarray]:
    """``render()`` pictures after replaying ``actions`` from ``reset(seed=seed)``; step t = after t actions."""
    env = make_env({"task": task, "action_dims": action_dims}, render_mode="rgb_array", render_size=size,
                   camera=people_camera())
    wanted, frames = set(int(s) for s in steps), {}
    try:
        env.reset(seed=seed)
        if 0 in wanted:
            frames[0] = env.render()
        for t, a in enumerate(actions, start=1):
            env.step(a)
            if t in wanted:
                frames[t] = env.render()
            if t >= max(wanted):
                break
    finally:
        env.close()
    return [frames[int(s)] for s in steps]


@dataclass
class PolicyEpisode:
    """One deterministic episode of a trained policy, as pictures: ``frames`` (T+1 pictures, H x W x 3 uint8; frame t
    is the scene after t actions), ``rewards`` (T,), whether it ended in success, and where the policy came from."""

    frames: list[np.ndarray]
    rewards: np.ndarray
    success: bool
    seed: int
    policy: str
    config: Any

    def __len__(self) -> int:
        return len(self.rewards)


def policy_episode(policy_path: str, seed: int, size: tuple[int, int] = (240, 180)) -> PolicyEpisode:
    """Roll out a trained policy (a checkpoint or an exported policy file, ``evaluation.load_agent``) for one
    episode from ``reset(seed=seed)``, without exploration noise, and take a picture after every step with the
    book's camera (a pixel policy's pictures come from its own camera instead: in the env that camera is also the
    one its observations come from)."""
    import os

    import gymnasium as gym

    from ddpgfd_core.run.evaluation import load_agent

    agent, config = load_agent(policy_path)
    camera = {} if config.env.obs == "pixels" else {"camera": people_camera()}
    env = gym.make(config.env.env_id, disable_env_checker=True, render_mode="rgb_array", render_size=size,
                   **camera, **config.env.make_kwargs())
    try:
        obs, info = env.reset(seed=seed)
        frames, rewards, done = [env.render()], [], False
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(obs, explore=False))
            frames.append(env.render())
            rewards.append(float(reward))
            done = terminated or truncated
    finally:
        env.close()
    return PolicyEpisode(frames=frames, rewards=np.array(rewards, np.float32), success=bool(info["is_success"]),
                         seed=int(seed), policy=os.path.basename(str(policy_path)), config=config)


def animate_frames(frames: Sequence[np.ndarray], titles: Sequence[str] | None = None, interval_ms: int = 150,
                   scale: float = 1.0, frame_format: str = "jpeg", quality: int = 70) -> Any:
    """The frames as an animation a reader can play, pause and step through (``matplotlib.animation``'s HTML writer:
    self-contained HTML and JavaScript that plays in a saved notebook without a running kernel).

    Each frame is shown pixel for pixel (``scale`` 1) with its title written in its top left corner; JPEG frames at
    ``quality`` (1-95) keep 50 frames of 256 x 192 pixels to about 300 kB. Returns ``IPython.display.HTML``.
    """
    import tempfile
    from pathlib import Path

    import matplotlib.pyplot as plt
    from IPython.display import HTML
    from matplotlib.animation import FuncAnimation, HTMLWriter

    if not len(frames):
        raise ValueError("animate_frames needs at least one frame.")
    if titles is not None and len(titles) != len(frames):
        raise ValueError(f"titles has {len(titles)} entries for {len(frames)} frames; give one per frame.")
    if frame_format not in HTMLWriter.supported_formats:
        raise ValueError(f"frame_format={frame_format!r} is not allowed; use one of {HTMLWriter.supported_formats}.")
    h, w = frames[0].shape[:2]
    dpi = 100
    fig = plt.figure(figsize=(scale * w / dpi, scale * h / dpi), dpi=dpi)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    image = ax.imshow(frames[0], interpolation="nearest")
    ax.axis("off")
    text = ax.text(0.02, 0.97, titles[0] if titles is not None else "", transform=ax.transAxes, va="top",
                   fontsize=9, bbox={"facecolor": "white", "alpha": 0.75, "edgecolor": "none", "pad": 2})

    def draw(i: int) -> tuple[Any, ...]:
        image.set_data(frames[i])
        if titles is not None:
            text.set_text(titles[i])
        return image, text

    animation = FuncAnimation(fig, draw, frames=len(frames), interval=interval_ms, blit=False)
    writer = HTMLWriter(fps=1000.0 / interval_ms, embed_frames=True, default_mode="once")
    writer.frame_format = frame_format
    kwargs = {"pil_kwargs": {"quality": int(quality)}} if frame_format == "jpeg" else {}
    try:
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder, "animation.html")
            animation.save(str(path), writer=writer, dpi=dpi, savefig_kwargs=kwargs)
            html = path.read_text()
    finally:
        plt.close(fig)
    return HTML(html)


def play_policy(policy_path: str, seed: int, size: tuple[int, int] = (256, 192), interval_ms: int = 150,
                scale: float = 1.0) -> tuple[Any, PolicyEpisode]:
    """:func:`policy_episode` as a playable animation, each frame titled with its step, the reward of the step that
    led there and whether the object is at its goal. Returns (the ``HTML`` to display, the episode)."""
    episode = policy_episode(policy_path, seed, size)
    cfg = episode.config
    titles = [f"{cfg.method}, {cfg.env.obs}: reset(seed={seed})"] + \
        [f"step {t}: reward {r:g}" + ("  (at the goal)" if r > 0 else "") for t, r in enumerate(episode.rewards, 1)]
    return animate_frames(episode.frames, titles, interval_ms, scale), episode


def plot_run(result: RunResult, keys: Sequence[str] = ("success_rate", "q_mean"), title: str = ""):
    """One panel per metric of a run, against env steps."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(keys), figsize=(3.6 * len(keys), 2.9), squeeze=False)
    for ax, key in zip(axes[0], keys):
        x, y = result.curve(key)
        ax.plot(x, y, marker="o", ms=3)
        ax.set(xlabel="env steps", title=key)
        if key.endswith("success_rate") or key == "q_filter_pass":
            ax.set_ylim(-0.03, 1.03)
    cfg = result.config
    fig.suptitle(title or f"{cfg.method} on {cfg.env.task}, seed {cfg.train.seed}, {result.seconds:.0f} s", fontsize=10)
    fig.tight_layout()
    return fig


def plot_runs(runs: Sequence[tuple[str, RunResult]], keys: Sequence[str] = ("success_rate", "q_mean"), title: str = "",
              colors: Sequence[str] | None = None):
    """Several runs' curves overlaid, one panel per metric, with a legend of the runs' ``labels``: the last run is
    drawn bold, earlier ones faded (a training widget's history of presses)."""
    import matplotlib.pyplot as plt

    if not runs:
        raise ValueError("runs=[] is not allowed; pass at least one (label, RunResult) pair.")
    colors = list(colors) if colors is not None else [f"C{i % 10}" for i in range(len(runs))]
    ncol = min(len(runs), 3)
    rows = -(-len(runs) // ncol)
    height = 2.9 + 0.22 * rows
    fig, axes = plt.subplots(1, len(keys), figsize=(3.6 * len(keys), height), squeeze=False)
    lines = []
    for i, ((label, result), color) in enumerate(zip(runs, colors)):
        last = i == len(runs) - 1
        for j, (ax, key) in enumerate(zip(axes[0], keys)):
            x, y = result.curve(key)
            (line,) = ax.plot(x, y, marker="o", ms=3 if last else 2, lw=2.0 if last else 1.0,
                              alpha=1.0 if last else 0.4, color=color, label=label, zorder=3 if last else 2)
            if j == 0:
                lines.append(line)
    for ax, key in zip(axes[0], keys):
        ax.set(xlabel="env steps", title=key)
        if key.endswith("success_rate") or key == "q_filter_pass":
            ax.set_ylim(-0.03, 1.03)
    fig.legend(lines, [label for label, _ in runs], loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, (0.22 * rows + 0.1) / height, 1, 1))
    return fig


def policy_and_q(agent: Any, state: np.ndarray, actions: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The actor's actions pi(s) (N, A) for raw ``state`` rows (N, S) and critic 1's Q1(s, a) (N,) of ``actions``
    (default: the actor's own), both on the agent's normalised inputs, as ``Agent.act`` and ``Agent.update`` see
    them. (Feeding raw states to networks trained on normalised ones gives numbers, just wrong ones.)"""
    import torch

    with torch.no_grad():
        s = agent.normalize({"state": torch.as_tensor(np.asarray(state, np.float32))})["state"]
        pi = agent.actor({"state": s})[0].float()
        a = pi if actions is None else torch.as_tensor(np.asarray(actions, np.float32))
        q = agent.critic(s, a)[0].float()
    return pi.numpy(), q.numpy()


def random_episodes(task: str = "pick_and_place", action_dims: int = 5, n: int = 10, seed: int = 0,
                    obs_keys: Sequence[str] = ("state",)) -> list[Any]:
    """``n`` Kuka episodes of uniformly random actions as replay ``Episode`` objects (what an untrained agent
    stores). Episode i resets with seed ``seed + i``; actions come from ``default_rng(seed)``."""
    from ddpgfd_core.algo.replay import DETECTION_KEYS, Episode

    env = make_env({"task": task, "action_dims": action_dims})
    rng = np.random.default_rng(seed)
    policy = FunctionPolicy(lambda obs: rng.uniform(-1.0, 1.0, action_dims).astype(np.float32))
    keys = [*obs_keys, *DETECTION_KEYS]
    try:
        runs = [record_episode(env, policy, seed + i, keys=keys, info_keys=DETECTION_KEYS, dtype=None)
                for i in range(n)]
    finally:
        env.close()
    return [Episode(obs=e.obs, actions=e.actions, rewards=e.rewards, terminated=e.terminated, success=e.success)
            for e in runs]


def plot_rule_comparison(results: dict[str, list[RunResult]], keys: Sequence[str] = ("success_rate", "q_demo",
                                                                                       "q_filter_pass")):
    """Mean (line) and single seeds (thin) of each metric per demo-reward rule, against env steps."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(keys), figsize=(3.5 * len(keys), 3.3), squeeze=False)
    for ax, key in zip(axes[0], keys):
        for rule, runs in results.items():
            curves = [r.curve(key) for r in runs]
            x = curves[0][0]
            ys = np.stack([c[1] for c in curves])
            line, = ax.plot(x, np.nanmean(ys, axis=0), lw=2, label=f"{rule} ({len(runs)} seeds)")
            for y in ys:
                ax.plot(x, y, lw=0.6, alpha=0.5, color=line.get_color())
        ax.set(xlabel="env steps", title=key)
        if key in ("success_rate", "q_filter_pass"):
            ax.set_ylim(-0.03, 1.03)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


__all__ = ["plot_rule_comparison", "policy_and_q", "random_episodes", "animate_frames", "demo_with_stages", "frame_strip", "people_camera", "play_policy", "plot_run",
           "plot_runs", "policy_episode", "PolicyEpisode", "render_steps", "stage_starts", "StageLog", "TASK_TITLES"]
