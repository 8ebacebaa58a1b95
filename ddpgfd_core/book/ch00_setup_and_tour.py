"""Chapter 00 (``notebooks/00_setup_and_tour.ipynb``): the installation check and the tour's pictures."""

from __future__ import annotations

import os
import sys

from ddpgfd_core.book.figures import (TASK_TITLES, demo_with_stages, frame_strip, people_camera, render_steps,
                                      stage_starts)
from ddpgfd_core.envs import KUKA_ENV_IDS


def check_installation() -> list[tuple[str, bool, str]]:
    """Checks that the book can run here: versions, env ids, one reset and one picture. Rows (check, ok, detail)."""
    import gymnasium as gym

    rows: list[tuple[str, bool, str]] = [("python", sys.version_info >= (3, 11), sys.version.split()[0])]
    for name in ("numpy", "torch", "gymnasium", "pybullet", "matplotlib", "ipywidgets"):
        try:
            module = __import__(name)
            version = getattr(module, "__version__", "")
            if name == "pybullet":
                import importlib.metadata as md

                version = md.version("pybullet")
            rows.append((name, True, str(version)))
        except Exception as exc:  # noqa: BLE001 - report anything that stops the import
            rows.append((name, False, f"{type(exc).__name__}: {exc}"))
    import ddpgfd_core
    from ddpgfd_core.envs import KUKA_ENV_IDS, TOY_ENV_IDS

    rows.append(("ddpgfd_core", True, f"{ddpgfd_core.__version__} at {os.path.dirname(ddpgfd_core.__file__)}"))
    for env_id in list(KUKA_ENV_IDS.values()) + list(TOY_ENV_IDS.values()):
        ok = env_id in gym.registry
        rows.append((f"registered {env_id}", ok, "yes" if ok else "missing: is ddpgfd_core imported?"))
    try:
        env = gym.make(KUKA_ENV_IDS["pick_and_place"], render_mode="rgb_array", render_size=(64, 48))
        env.reset(seed=0)
        picture = env.render()
        env.close()
        rows.append(("Kuka reset + render", picture is not None and picture.shape == (48, 64, 3), f"picture {picture.shape}"))
    except Exception as exc:  # noqa: BLE001
        rows.append(("Kuka reset + render", False, f"{type(exc).__name__}: {exc}"))
    return rows


def print_checks(rows: list[tuple[str, bool, str]]) -> bool:
    """Print the rows of :func:`check_installation`; True when every check passed."""
    width = max(len(r[0]) for r in rows)
    for name, ok, detail in rows:
        print(f"{'ok  ' if ok else 'FAIL'} {name:<{width}}  {detail}")
    return all(ok for _, ok, _ in rows)


def task_pictures(seed: int = 0, size: tuple[int, int] = (320, 240), action_dims: int = 5):
    """One ``render()`` picture of each Kuka task after ``reset(seed=seed)``; returns the matplotlib figure."""
    import gymnasium as gym
    import matplotlib.pyplot as plt

    paper_tasks = {task: KUKA_ENV_IDS[task] for task in TASK_TITLES}  # the paper's three (not the elongated set)
    fig, axes = plt.subplots(1, len(paper_tasks), figsize=(3.3 * len(paper_tasks), 2.8))
    for ax, (task, env_id) in zip(axes, paper_tasks.items()):
        env = gym.make(env_id, action_dims=action_dims, render_mode="rgb_array", render_size=size, camera=people_camera())
        env.reset(seed=seed)
        ax.imshow(env.render())
        env.close()
        ax.set_title(f"{TASK_TITLES[task]}\n{env_id}", fontsize=9)
        ax.axis("off")
    fig.suptitle(f"the three tasks after reset(seed={seed}); the green ball is the goal", fontsize=10)
    fig.tight_layout()
    return fig


def demo_strip(task: str = "pick_and_place", action_dims: int = 5, seed: int = 0, size: tuple[int, int] = (240, 180)):
    """A scripted demo as a strip of frames, one at the start of each stage and one at the end (like Fig. 1).

    Returns (figure, episode, stages).
    """
    episode, stages = demo_with_stages(task, action_dims, seed)
    starts = stage_starts(stages)
    steps = [t for t, _ in starts] + [len(episode)]
    labels = [f"t={t}: {s}" for t, s in starts] + [f"t={len(episode)}: end, success={episode.success}"]
    frames = render_steps(task, action_dims, seed, episode.actions, steps, size)
    title = f"{TASK_TITLES.get(task, task)}, scripted demonstrator, {action_dims}-D actions, reset(seed={seed})"
    return frame_strip(frames, labels, title), episode, stages


__all__ = ["check_installation", "demo_strip", "print_checks", "task_pictures"]
