"""Chapter 00 (``notebooks/00_setup_and_tour.ipynb``): the installation check, the tour's pictures, a shipped
learned policy in motion, and the chapter's exercise checkers."""

from __future__ import annotations

import json
import os
import sys
from typing import Any

import numpy as np

from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck
from ddpgfd_core.book.figures import (TASK_TITLES, demo_with_stages, frame_strip, people_camera, render_steps,
                                      stage_starts)
from ddpgfd_core.book.runtime import RESULTS_DIR, ROOT
from ddpgfd_core.envs import KUKA_ENV_IDS

SHIPPED_POLICY = os.path.join(ROOT, "data", "checkpoints", "pick_and_place_ours_state_fixes_s0.pt")
"""The policy chapter 00 plays: the paper's agent (``ours``, state actor, 5-D) after 2e5 env steps of the fidelity
rerun, seed 0 (``python -m ddpgfd_core export``; its manifest names the run and commit)."""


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
    frames = render_steps(task, action_dims, seed=seed, actions=episode.actions, steps=steps, size=size)
    title = f"{TASK_TITLES.get(task, task)}, scripted demonstrator, {action_dims}-D actions, reset(seed={seed})"
    return frame_strip(frames, labels, title), episode, stages


def shipped_policy(path: str = SHIPPED_POLICY) -> dict[str, Any]:
    """What is known about a shipped policy file: its manifest (``<file>.manifest.json``: training run, commit,
    env steps) and its row of ``data/results/policies.json`` (success rate over 50 evaluation episodes, seed 7),
    None when the file has not been evaluated there. Raises ``FileNotFoundError`` when the file is missing."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no policy file at {path}; the book ships it in data/checkpoints/.")
    with open(path + ".manifest.json") as f:
        manifest = json.load(f)
    evaluation = None
    results = os.path.join(RESULTS_DIR, "policies.json")
    if os.path.isfile(results):
        with open(results) as f:
            record = json.load(f)
        row = next((r for r in record["policies"] if r["file"] == os.path.basename(path)), None)
        if row is not None:
            evaluation = {**row, "command": record["command"], "commit": record["commit"], "seed": record["seed"]}
    return {"path": path, "manifest": manifest, "evaluation": evaluation}


# ----------------------------------------------------------------------------------------------- exercises
def tcp_target(tcp: np.ndarray, action: np.ndarray) -> np.ndarray:
    """Where one step of the Kuka env asks the TCP to go (m): ``tcp`` (3,) plus ``MAX_MOVE`` times the first three
    action numbers (clipped to [-1, 1]), kept inside the workspace box (``KukaGoalEnv.step``). The reference of
    chapter 00's exercise 4."""
    from ddpgfd_core.envs.kuka_env import MAX_MOVE, WORKSPACE_HIGH, WORKSPACE_LOW

    a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
    return np.clip(np.asarray(tcp, np.float64) + a[:3] * MAX_MOVE, WORKSPACE_LOW, WORKSPACE_HIGH)


def _tcp_cases(seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    cases = [(np.array([0.55, 0.0, 0.25]), np.array([1.0, 0.0, 0.0, 0.0, 1.0])),  # a plain step along x
             (np.array([0.55, 0.0, 0.04]), np.array([0.0, 0.0, -1.0, 0.3, -1.0])),  # down onto the floor of the box
             (np.array([0.74, 0.24, 0.39]), np.array([2.0, 3.0, 1.5, 0.0, 0.0]))]  # past the corner, past [-1, 1]
    for _ in range(7):
        cases.append((rng.uniform([0.38, -0.25, 0.03], [0.75, 0.25, 0.40]), rng.uniform(-1.5, 1.5, 5)))
    return cases


check_tcp_target = FunctionCheck(
    tcp_target, _tcp_cases, "my_tcp_target",
    doc="Chapter 00's exercise 4: ``fn(tcp, action)`` against :func:`tcp_target` on ten hidden cases.",
    hint="Read the module docstring of ddpgfd_core/envs/kuka_env.py: how far one unit of action moves the TCP, what "
         "happens to an action outside [-1, 1], and the box the TCP is kept in (try a TCP in a corner of the box and "
         "an action pushing out of it).")



def _stack_goal_length() -> int:
    import gymnasium as gym

    env = gym.make("ddpgfd/KukaStack-v0")
    try:
        return int(env.observation_space["desired_goal"].shape[0])
    finally:
        env.close()


check_goal_length = AnswerCheck(
    _stack_goal_length, doc="Exercise 1: the length of ``desired_goal`` in the stacking task.",
    hint="print(stack.observation_space) and read the shape of desired_goal; how many blocks does the goal place?",
    explain="the critic's state ends with this goal too (chapter 02).")

__all__ = ["check_goal_length", "check_installation", "check_tcp_target", "demo_strip", "print_checks", "SHIPPED_POLICY",
           "shipped_policy", "task_pictures", "tcp_target"]
