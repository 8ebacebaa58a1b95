"""The book's plumbing: run sizes, executing the chapters, and the helpers the chapters call but do not show.

Every training cell of the book reads one run size from the environment variable ``DDPGFD_SIZE``:

* ``quick``: seconds; what CI and the tests use;
* ``class``: about a minute per training cell on a laptop CPU (the default);
* ``full``: reads shipped results from ``data/`` (or tells you which CLI command makes them).

Besides the plumbing (``run_size``, ``notebook_paths``, ``execute_notebooks``, ``open_jupyterlab``) this module
holds what a chapter needs but a reader should not have to read as notebook code: pictures (task views, frame
strips), measurements (how often a random policy sees a reward, how often demo transitions are sampled), short
training recipes that call :class:`ddpgfd_core.train.Trainer` with a chapter's settings, and the exercise
checkers. None of it is core code: the agent, the replay buffer and the losses live in their own modules and
are only called from here. Every function that draws random numbers takes a ``seed``.
"""

from __future__ import annotations

import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

SIZES: tuple[str, ...] = ("quick", "class", "full")
ENV_VAR = "DDPGFD_SIZE"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS_DIR = os.path.join(ROOT, "data", "results")


# ==================================================================================================================
# Run sizes and executing the book
# ==================================================================================================================
def run_size() -> str:
    """The run size chosen by ``DDPGFD_SIZE`` (``class`` when unset)."""
    size = os.environ.get(ENV_VAR, "class").strip().lower() or "class"
    if size not in SIZES:
        raise ValueError(f"{ENV_VAR}={size!r} is not a run size; choose one of {SIZES}.")
    return size


def by_size(quick: Any, class_: Any, full: Any = None, size: str | None = None) -> Any:
    """The value for the current run size (``full`` falls back to ``class_`` when not given)."""
    size = size or run_size()
    if size not in SIZES:
        raise ValueError(f"size must be one of {SIZES}, got {size!r}.")
    return {"quick": quick, "class": class_, "full": class_ if full is None else full}[size]


def notebook_paths(folder: str | None = None) -> list[str]:
    """The chapters, in reading order (file names start with their two-digit number)."""
    folder = folder or os.path.join(ROOT, "notebooks")
    return sorted(glob.glob(os.path.join(folder, "[0-9][0-9]_*.ipynb")))


def execute_notebooks(paths: list[str], out_dir: str, size: str | None = None, timeout: int = 1800) -> list[dict[str, Any]]:
    """Execute each notebook top to bottom in a fresh kernel; write the executed copy to ``out_dir``."""
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    if size is not None:
        if size not in SIZES:
            raise ValueError(f"size must be one of {SIZES}, got {size!r}.")
        os.environ[ENV_VAR] = size
    os.makedirs(out_dir, exist_ok=True)
    results = []
    for path in paths:
        nb = nbformat.read(path, as_version=4)
        client = NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=False,  # diff-clean copies
                                resources={"metadata": {"path": os.path.dirname(path)}})
        start = time.perf_counter()
        status = "ok"
        try:
            client.execute()
        except CellExecutionError as exc:
            status = f"error: {str(exc).strip().splitlines()[-1][:200]}"
        nbformat.write(nb, os.path.join(out_dir, os.path.basename(path)))
        results.append({"notebook": os.path.basename(path), "status": status, "seconds": time.perf_counter() - start})
    return results


def open_jupyterlab() -> int:
    """Start JupyterLab on the notebooks folder (blocks until it is stopped with Ctrl-C)."""
    return subprocess.call([sys.executable, "-m", "jupyter", "lab", os.path.join(ROOT, "notebooks")])


# ==================================================================================================================
# Notebook preamble
# ==================================================================================================================
def _silence_c_stdout() -> None:
    """Send C-level writes to file descriptor 1 to /dev/null (Python's ``print`` is unaffected).

    pybullet prints ``argv[0]=`` from C every time it connects, and Jupyter copies such output into the notebook.
    Only called inside a Jupyter kernel, where ``sys.stdout`` is not file descriptor 1.
    """
    try:
        sys.stdout.flush()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    except OSError:
        pass


def setup(threads: int | None = None) -> str:
    """The first cell of every chapter: small PNG figures, one torch thread, quiet pybullet; prints the run size.

    ``threads`` (default ``DDPGFD_THREADS`` or 1): torch threads. The book's networks are small, so one thread is
    about as fast as several and leaves the other cores to the simulator. Returns the run size.
    """
    import matplotlib.pyplot as plt
    import torch

    plt.rcParams.update({
        "figure.dpi": 72, "savefig.dpi": 72, "figure.figsize": (7.5, 3.2), "font.size": 10,
        "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False, "axes.spines.right": False,
    })
    n = int(threads or os.environ.get("DDPGFD_THREADS", "1"))
    torch.set_num_threads(max(1, n))
    if "ipykernel" in sys.modules:
        stderr = os.dup(2)  # importing pybullet prints its build time on C stderr: hide that line only
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        try:
            import pybullet  # noqa: F401
        finally:
            os.dup2(stderr, 2)
            os.close(stderr)
            os.close(devnull)
        _silence_c_stdout()
    size = run_size()
    print(f"run size: {size}   (change it with {ENV_VAR}=quick|class|full before starting Jupyter)")
    return size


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


# ==================================================================================================================
# Pictures: tasks, frame strips, stage timelines (chapters 00 and 03)
# ==================================================================================================================
TASK_TITLES = {"pick_and_place": "pick-and-place", "stack": "stack blocks", "irregular": "irregular objects"}


def people_camera() -> Any:
    """The camera of the book's pictures: closer to the table than the agent's camera (same angles)."""
    from ddpgfd_core.envs.sim import CameraSpec

    return CameraSpec(target=(0.58, 0.0, 0.1), distance=0.6)


def task_pictures(seed: int = 0, size: tuple[int, int] = (320, 240), action_dims: int = 5):
    """One ``render()`` picture of each Kuka task after ``reset(seed=seed)``; returns the matplotlib figure."""
    import gymnasium as gym
    import matplotlib.pyplot as plt

    from ddpgfd_core.envs import KUKA_ENV_IDS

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


def frame_strip(frames: Sequence[np.ndarray], labels: Sequence[str] | None = None, title: str | None = None,
                width: float = 2.3):
    """Frames (each H x W x 3 uint8) side by side, each with its label; returns the figure."""
    import matplotlib.pyplot as plt

    n = len(frames)
    h, w = frames[0].shape[:2]
    fig, axes = plt.subplots(1, n, figsize=(width * n, width * h / w + 0.5), squeeze=False)
    for i, ax in enumerate(axes[0]):
        ax.imshow(frames[i])
        ax.axis("off")
        if labels is not None:
            ax.set_title(labels[i], fontsize=8)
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
    """One scripted demo from ``reset(seed=seed)``: the ``DemoEpisode`` and the demonstrator's stage at each step."""
    from ddpgfd_core.demos import make_env, record_episode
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


def render_steps(task: str, action_dims: int, seed: int, actions: np.ndarray, steps: Sequence[int],
                 size: tuple[int, int] = (240, 180)) -> list[np.ndarray]:
    """``render()`` pictures after replaying ``actions`` from ``reset(seed=seed)``; step t = after t actions."""
    from ddpgfd_core.demos import make_env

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


def plot_demo_timeline(episode: Any, stages: Sequence[str], title: str = ""):
    """The demo's stages over time with the object's height, the TCP's height and the gripper command."""
    import matplotlib.pyplot as plt

    t = np.arange(len(episode) + 1)
    fig, ax = plt.subplots(figsize=(7.5, 3.0))
    ax.plot(t, episode.obs["achieved_goal"][:, 2] * 100, label="object height (cm)")
    ax.plot(t, episode.obs["observation"][:, 9] * 100, label="TCP height (cm)")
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


# ==================================================================================================================
# Chapter 01: how often does a random policy ever see a reward?
# ==================================================================================================================
def visits_in_order(positions: np.ndarray, goals: np.ndarray, reward_fn: Callable[..., np.ndarray]) -> np.ndarray:
    """Step at which a trajectory has visited every goal in order, or ``inf``.

    positions (T+1, d), goals (k, d); ``reward_fn(achieved, desired)`` is an env's batched ``compute_reward``.
    Stage j is done at the first step, after stage j-1 was done, at which ``reward_fn`` gives 1 for goal j.
    """
    t = 0
    for g in goals:
        hits = np.flatnonzero(reward_fn(positions[t:], np.broadcast_to(g, positions[t:].shape)) > 0)
        if hits.size == 0:
            return np.inf
        t += int(hits[0])
    return float(t)


def random_walk_stages(stages: Sequence[int] = (1, 2, 3, 4), horizon: int = 400, episodes: int = 500,
                       seed: int = 0) -> dict[str, Any]:
    """PointReach with uniformly random actions: the step at which a k-stage task would first pay a reward.

    A k-stage task here means: visit k goals (drawn uniformly in the arena) in a given order, each within the
    env's own success radius. Every episode is a real PointReach rollout of ``horizon`` random steps; the same
    rollouts are scored for every k. Returns {"stages", "first" (len(stages), episodes) steps or inf, ...}.
    """
    import gymnasium as gym

    env = gym.make("ddpgfd/PointReach-v0", horizon=horizon).unwrapped
    rng = np.random.default_rng(seed)
    first = np.full((len(stages), episodes), np.inf)
    for e in range(episodes):
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
        positions = [obs["achieved_goal"]]
        for _ in range(horizon):
            obs, *_ = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
            positions.append(obs["achieved_goal"])
        positions = np.stack(positions)
        goals = np.concatenate([obs["desired_goal"][None], rng.uniform(-1.0, 1.0, (max(stages) - 1, 2))])
        for i, k in enumerate(stages):
            first[i, e] = visits_in_order(positions, goals[:k], env.compute_reward)
    return {"stages": list(stages), "first": first, "horizon": horizon, "episodes": episodes, "seed": seed,
            "threshold": env.goal_threshold}


KUKA_EVENTS = ("reach: TCP within 3 cm of the cube", "touch: cube moved 1 cm", "lift: cube 3 cm up",
               "goal: reward 1 (Eq. 8)")


def kuka_random_events(horizon: int = 300, episodes: int = 100, seed: int = 0, action_dims: int = 4) -> dict[str, Any]:
    """Pick-and-place with uniformly random actions: the first step of each event of ``KUKA_EVENTS``, or inf.

    The env's own episodes end after 50 steps; here each rollout runs ``horizon`` steps on the unwrapped env
    (stopping early if the cube leaves the table) to see whether a longer horizon would help.
    """
    import gymnasium as gym

    env = gym.make("ddpgfd/KukaPickAndPlace-v0", action_dims=action_dims).unwrapped
    rng = np.random.default_rng(seed)
    first = np.full((len(KUKA_EVENTS), episodes), np.inf)
    try:
        for e in range(episodes):
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
            start = obs["achieved_goal"][:3].copy()
            for t in range(1, horizon + 1):
                obs, reward, _, _, info = env.step(rng.uniform(-1.0, 1.0, action_dims))
                tcp, cube = obs["observation"][7:10], obs["achieved_goal"][:3]
                happened = (np.linalg.norm(tcp - cube) < 0.03, np.linalg.norm(cube - start) > 0.01,
                            cube[2] - env.task.rest_height > 0.03, reward > 0)
                for k, h in enumerate(happened):
                    if h and first[k, e] == np.inf:
                        first[k, e] = t
                if info["object_lost"]:
                    break
    finally:
        env.close()
    return {"events": list(KUKA_EVENTS), "first": first, "horizon": horizon, "episodes": episodes, "seed": seed}


STAGES_DONE = ("none", "above", "descend", "grasp", "lift", "carry")


def kuka_stages_left(random_steps: int = 50, episodes: int = 40, seed: int = 0, action_dims: int = 4) -> dict[str, Any]:
    """Pick-and-place where the scripted demonstrator does the first stages and a random policy the rest.

    For each j in 0..5 the demonstrator acts until it has finished j of its stages (ABOVE, DESCEND, GRASP, LIFT,
    CARRY; j = 5 means until the cube first reaches its goal), then ``random_steps`` uniformly random actions
    follow. Records whether the random part ever earned a reward. Episode i resets with seed ``seed + i``.
    """
    import gymnasium as gym

    from ddpgfd_core.envs.demonstrators import Stage, make_demonstrator

    env = gym.make("ddpgfd/KukaPickAndPlace-v0", action_dims=action_dims).unwrapped
    demonstrator = make_demonstrator(env)
    order = [Stage.ABOVE, Stage.DESCEND, Stage.GRASP, Stage.LIFT, Stage.CARRY]
    rng = np.random.default_rng(seed)
    seen = np.zeros((len(STAGES_DONE), episodes), bool)
    try:
        for j in range(len(STAGES_DONE)):
            for e in range(episodes):
                obs, info = env.reset(seed=seed + e)
                demonstrator.reset()
                for _ in range(200):  # the demonstrator's part
                    if j < len(order) and demonstrator.stage is order[j]:
                        break
                    if j == len(order) and info["is_success"]:
                        break
                    obs, _, _, _, info = env.step(demonstrator.act(obs))
                for _ in range(random_steps):  # the random part
                    obs, reward, _, _, info = env.step(rng.uniform(-1.0, 1.0, action_dims))
                    if reward > 0:
                        seen[j, e] = True
                        break
                    if info["object_lost"]:
                        break
    finally:
        env.close()
    return {"stages_done": list(STAGES_DONE), "seen": seen, "random_steps": random_steps, "episodes": episodes,
            "seed": seed}


def fraction_within(first: np.ndarray, horizons: np.ndarray) -> np.ndarray:
    """For first-event steps (..., E) and horizons (H,): fraction of episodes with the event by each horizon."""
    return (first[..., None, :] <= np.asarray(horizons)[:, None]).mean(axis=-1)


def plot_reward_visibility(walk: dict[str, Any], kuka: dict[str, Any], left: dict[str, Any]):
    """Three panels: PointReach k-stage random walks, Kuka random-policy events, Kuka with stages done for it."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12.5, 3.4))
    h = np.arange(0, walk["horizon"] + 1)
    for k, row in zip(walk["stages"], fraction_within(walk["first"], h)):
        axes[0].plot(h, row, label=f"{k} stage{'s' if k > 1 else ''}")
    axes[0].set(xlabel="horizon T (steps)", ylabel="P(reward seen by step T)", ylim=(-0.02, 1.02),
                title=f"PointReach, random actions\n{walk['episodes']} rollouts, seed {walk['seed']}")
    axes[0].axvline(20, color="0.5", ls=":", lw=1)
    axes[0].legend(fontsize=8)
    h = np.arange(0, kuka["horizon"] + 1)
    for name, row in zip(kuka["events"], fraction_within(kuka["first"], h)):
        axes[1].plot(h, row, label=name)
    axes[1].axvline(50, color="0.5", ls=":", lw=1)
    axes[1].set(xlabel="horizon T (steps)", ylim=(-0.02, 1.02),
                title=f"Kuka pick-and-place, random actions\n{kuka['episodes']} rollouts, seed {kuka['seed']}")
    axes[1].legend(fontsize=7)
    rate = left["seen"].mean(axis=1)
    axes[2].bar(range(len(rate)), rate, color="tab:green")
    axes[2].set_xticks(range(len(rate)), [f"{s}\n({len(rate) - 1 - i} left)" for i, s in enumerate(left["stages_done"])],
                       fontsize=8)
    axes[2].set(ylim=(0, 1.05), xlabel="stages done by the demonstrator",
                title=f"then {left['random_steps']} random steps: P(reward)\n{left['episodes']} episodes each, seed {left['seed']}")
    fig.tight_layout()
    return fig


# ==================================================================================================================
# Training recipes (chapters 02 and 04): the library's Trainer with a chapter's settings
# ==================================================================================================================
@dataclass
class RunResult:
    """What a notebook gets back from a training recipe."""

    config: Any
    """The ``RunConfig`` the run used."""
    metrics: list[dict[str, Any]]
    """The lines of ``metrics.jsonl``: one per evaluation (plus one after pre-training)."""
    trainer: Any
    """The ``Trainer``: ``trainer.agent``, ``trainer.replay``, ``trainer.env``."""
    seconds: float
    summary: dict[str, Any] = field(default_factory=dict)

    def curve(self, key: str, kind: str = "eval") -> tuple[np.ndarray, np.ndarray]:
        """(env_steps, values) of one metric over the evaluation lines (NaN where the line lacks it)."""
        lines = [m for m in self.metrics if m.get("kind") == kind]
        return (np.array([m["env_steps"] for m in lines]),
                np.array([m.get(key, np.nan) for m in lines], dtype=float))


class _Live:
    """Calls ``live(result_so_far)`` after every evaluation of a run (for a live curve in a widget)."""

    def __init__(self, live: Callable[[RunResult], None] | None, config: Any, out: str, start: float) -> None:
        self.live, self.config, self.out, self.start, self.seen = live, config, out, start, 0

    def __call__(self, trainer: Any) -> None:
        if self.live is None:
            return
        from ddpgfd_core.results import read_metrics

        lines = read_metrics(os.path.join(self.out, "metrics.jsonl"))
        if len(lines) > self.seen:
            self.seen = len(lines)
            self.live(RunResult(self.config, lines, trainer, time.perf_counter() - self.start))


def run_config(config: Any, live: Callable[[RunResult], None] | None = None) -> RunResult:
    """Train ``config`` with :class:`ddpgfd_core.train.Trainer` in a temporary folder (removed afterwards)."""
    from ddpgfd_core.train import Trainer

    out = tempfile.mkdtemp(prefix="ddpgfd-book-")
    try:
        start = time.perf_counter()
        trainer = Trainer(config, out)
        summary = trainer.run(callback=_Live(live, config, out, start))
        seconds = time.perf_counter() - start
        from ddpgfd_core.results import read_metrics

        lines = read_metrics(os.path.join(out, "metrics.jsonl"))
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return RunResult(config, lines, trainer, seconds, summary)


#: PointReach settings shared by chapters 02 and 04: small networks and a goal radius of 0.2 (an "easy goal").
POINT_REACH = dict(task="point_reach", obs="state", action_dims=2, actor_hidden=(64, 64), critic_hidden=(64, 64),
                   batch_size=64, updates_per_step=0.5, eval_episodes=20, progress=False, capacity=20_000,
                   env_kwargs={"goal_threshold": 0.2})


def _check_int(name: str, value: Any, low: int) -> None:
    """``value`` is an integer >= ``low`` (a widget's text box may hold anything)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name}={value!r} is not allowed; use an integer >= {low}.")


def ddpg_config(lr_actor: float = 1e-3, lr_critic: float = 1e-3, tau: float = 0.01, noise_sigma: float = 0.2,
                steps: int | None = None, seed: int = 0, exploration: str = "gaussian") -> Any:
    """Chapter 02's run: plain DDPG (``make_config("ddpg")``) on PointReach with a 0.2 goal radius, no demos."""
    from ddpgfd_core.config import make_config

    steps = steps if steps is not None else by_size(1500, 8000)
    _check_int("steps", steps, 1)
    return make_config("ddpg", **POINT_REACH, steps=steps, seed=seed, lr_actor=lr_actor, lr_critic=lr_critic,
                       tau=tau, noise_sigma=noise_sigma, exploration=exploration, learning_starts=500,
                       eval_every=max(steps // 10, 100))


def train_ddpg(lr_actor: float = 1e-3, lr_critic: float = 1e-3, tau: float = 0.01, noise_sigma: float = 0.2,
               steps: int | None = None, seed: int = 0, live: Callable[[RunResult], None] | None = None) -> RunResult:
    """Train chapter 02's DDPG run (see :func:`ddpg_config`); ``steps`` defaults to the run size."""
    return run_config(ddpg_config(lr_actor, lr_critic, tau, noise_sigma, steps, seed), live)


def demo_reward_config(demo_reward: str = "all_ones", steps: int | None = None, seed: int = 0,
                       lambda_bc: float = 5.0, q_filter: bool = True, demo_episodes: int = 10,
                       pretrain_steps: int | None = None) -> Any:
    """Chapter 04's run: the paper's agent (``make_config("ours")``, state actor) on PointReach with scripted demos
    whose rewards follow ``demo_reward`` (``all_ones`` = the paper, ``sparse_last`` = Eq. 7)."""
    from ddpgfd_core.config import make_config

    steps = steps if steps is not None else by_size(600, 3000)
    _check_int("steps", steps, 1)
    pretrain_steps = pretrain_steps if pretrain_steps is not None else by_size(100, 500)
    return make_config("ours", **POINT_REACH, steps=steps, seed=seed, demo_reward=demo_reward, lambda_bc=lambda_bc,
                       q_filter=q_filter, demo_episodes=demo_episodes, pretrain_steps=pretrain_steps, lr_actor=1e-3,
                       eval_every=max(steps // 10, 50))


def train_demo_reward(demo_reward: str = "all_ones", steps: int | None = None, seed: int = 0, lambda_bc: float = 5.0,
                      q_filter: bool = True, live: Callable[[RunResult], None] | None = None) -> RunResult:
    """Train chapter 04's run (see :func:`demo_reward_config`)."""
    return run_config(demo_reward_config(demo_reward, steps, seed, lambda_bc, q_filter), live)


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
    from ddpgfd_core.config import AgentConfig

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


# ==================================================================================================================
# Chapter 03: the replay buffer and how often demos are sampled
# ==================================================================================================================
def random_episodes(task: str = "pick_and_place", action_dims: int = 5, n: int = 10, seed: int = 0,
                    obs_keys: Sequence[str] = ("state",)) -> list[Any]:
    """``n`` Kuka episodes of uniformly random actions as replay ``Episode`` objects (what an untrained agent
    stores). Episode i resets with seed ``seed + i``; actions come from ``default_rng(seed)``."""
    from ddpgfd_core.demos import make_env
    from ddpgfd_core.replay import DETECTION_KEYS, Episode

    env = make_env({"task": task, "action_dims": action_dims})
    rng = np.random.default_rng(seed)
    episodes = []
    try:
        for i in range(n):
            obs, info = env.reset(seed=seed + i)
            rows = {k: [obs[k]] for k in obs_keys} | {k: [info[k]] for k in DETECTION_KEYS}
            actions, rewards, done = [], [], False
            while not done:
                a = rng.uniform(-1.0, 1.0, action_dims).astype(np.float32)
                obs, r, terminated, truncated, info = env.step(a)
                for k in obs_keys:
                    rows[k].append(obs[k])
                for k in DETECTION_KEYS:
                    rows[k].append(info[k])
                actions.append(a)
                rewards.append(r)
                done = terminated or truncated
            episodes.append(Episode(obs={k: np.stack(v) for k, v in rows.items()}, actions=np.stack(actions),
                                    rewards=np.asarray(rewards, np.float32), terminated=bool(terminated),
                                    success=bool(info["is_success"])))
    finally:
        env.close()
    return episodes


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


def sampling_shares(demo_episodes: Sequence[Any], agent_episodes: Sequence[Any], alpha: float, eps_demo: float,
                    td_sq_demo: float = 0.01, td_sq_agent: float = 0.01, eps: float = 1e-6, batches: int = 200,
                    batch_size: int = 64, seed: int = 0) -> dict[str, float]:
    """How often a ``PrioritizedReplay`` with these episodes samples a demo transition.

    Every transition gets the paper's priority p_i = delta_i^2 + eps (+ eps_D for demos) (the gradient term set
    to 0), computed by ``losses.priorities``, with delta_i^2 drawn from an exponential distribution of mean
    ``td_sq_demo`` or ``td_sq_agent`` (``default_rng(seed)``). Returns the measured demo share over
    ``batches`` batches, the exact share sum_demo p^alpha / sum p^alpha, and the share under uniform sampling.
    """
    import torch

    from ddpgfd_core import losses
    from ddpgfd_core.replay import PrioritizedReplay

    if not (isinstance(alpha, (int, float)) and 0.0 <= alpha <= 1.0):
        raise ValueError(f"alpha={alpha!r} is not allowed; use a number in [0, 1].")
    for name, value in (("eps_demo", eps_demo), ("td_sq_demo", td_sq_demo), ("td_sq_agent", td_sq_agent)):
        if not (isinstance(value, (int, float)) and 0.0 <= value < float("inf")):
            raise ValueError(f"{name}={value!r} is not allowed; use a number >= 0.")
    if not eps > 0:
        raise ValueError(f"eps={eps!r} is not allowed; use a number > 0.")
    _check_int("seed", seed, 0)
    _check_int("batches", batches, 1)
    _check_int("batch_size", batch_size, 1)
    rng = np.random.default_rng(seed)
    capacity = sum(len(e) + 1 for e in agent_episodes)
    replay = PrioritizedReplay(capacity, 0.98, np.random.default_rng([seed, 1]), obs_keys=("state",), n_step=1,
                               alpha=alpha, demo_reward="env")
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
    return {"measured": float(sampled.mean()), "exact": float(pa[is_demo].sum() / pa.sum()),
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
        rows = [sampling_shares(demo_episodes, agent_episodes, a, eps_d, td_sq, td_sq, batches=batches, seed=seed)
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


# ==================================================================================================================
# Chapter 04: the demo reward, the critic's values of demo actions, the Q-filter
# ==================================================================================================================
def shipped_demo_path(task: str, action_dims: int) -> str | None:
    """The repository's demo file ``data/demos/<task>_<action_dims>d.npz``, or None when it is not there."""
    path = os.path.join(ROOT, "data", "demos", f"{task}_{action_dims}d.npz")
    return path if os.path.isfile(path) else None


def demo_file(task: str, action_dims: int, episodes: int, seed: int = 0) -> str:
    """A demo file to train from: the shipped one when it exists, else ``episodes`` freshly recorded demos (from
    ``seed``) saved in a temporary folder. Prints which."""
    path = shipped_demo_path(task, action_dims)
    if path is not None:
        print(f"using the shipped demo file data/demos/{os.path.basename(path)}")
        return path
    from ddpgfd_core.demos import collect_demos, save_demos

    path = os.path.join(tempfile.mkdtemp(prefix="ddpgfd-book-"), f"{task}_{action_dims}d.npz")
    save_demos(collect_demos(task, action_dims, episodes, seed), path, command=f"book.demo_file(seed={seed})")
    print(f"no shipped demo file for {task} {action_dims}-D: recorded {episodes} demos from seed {seed} instead")
    return path


def demo_q_values(agent: Any, episode: Any) -> tuple[np.ndarray, np.ndarray]:
    """Q1(s_t, a_t) for a demo's own actions and Q1(s_t, pi(s_t)) for the actor's, along one episode: (T,), (T,)."""
    import torch

    state = torch.from_numpy(np.asarray(episode.obs["state"][:-1], np.float32))
    actions = torch.from_numpy(np.asarray(episode.actions, np.float32))
    with torch.no_grad():
        pi = agent.actor({"state": state})[0]
        q = agent.critic(torch.cat([state, state]), torch.cat([actions, pi]))[0]
    t = len(episode)
    return q[:t].numpy(), q[t:].numpy()


def pretrain_on_demos(demo_path: str, demo_reward: str, updates: int, chunk: int = 50, seed: int = 0,
                      demo_episodes: int = 10, **overrides: Any) -> dict[str, Any]:
    """Pre-train the paper's agent (state actor) on Kuka pick-and-place demos only, recording diagnostics.

    Builds a ``Trainer`` for ``make_config("ours", obs="state", demo_reward=...)`` with the demo file at
    ``demo_path`` and calls ``agent.pretrain`` in chunks of ``chunk`` updates (what ``Trainer.run`` does before
    its first env step). Returns the trainer and per-chunk means of q_demo, q_pi_demo, q_filter_pass, ...
    """
    from ddpgfd_core.config import make_config
    from ddpgfd_core.train import Trainer

    settings = dict(task="pick_and_place", obs="state", action_dims=5, steps=1, seed=seed, demo_reward=demo_reward,
                    demo_path=demo_path, demo_episodes=demo_episodes, pretrain_steps=updates, eval_episodes=1,
                    progress=False, capacity=1000, actor_hidden=(128, 128), critic_hidden=(128, 128))
    config = make_config("ours", **{**settings, **overrides})
    out = tempfile.mkdtemp(prefix="ddpgfd-book-")
    try:
        trainer = Trainer(config, out)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    rows, done = [], 0
    start = time.perf_counter()
    while done < updates:
        n = min(chunk, updates - done)
        means = trainer.agent.pretrain(trainer.replay, n, config.train.batch_size, config.replay.beta0)
        done += n
        rows.append({"updates": done, **means})
    return {"trainer": trainer, "config": config, "rows": rows, "seconds": time.perf_counter() - start}


def plot_pretraining(runs: dict[str, dict[str, Any]], gamma: float = 0.98):
    """Per demo-reward rule: Q1 of demo actions and of the actor's actions, and the Q-filter pass rate."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
    for rule, run in runs.items():
        u = [r["updates"] for r in run["rows"]]
        line, = axes[0].plot(u, [r.get("q_demo", np.nan) for r in run["rows"]], label=f"{rule}: Q1(s, a_D)")
        axes[0].plot(u, [r.get("q_pi_demo", np.nan) for r in run["rows"]], ls="--", color=line.get_color(),
                     label=f"{rule}: Q1(s, pi(s))")
        axes[1].plot(u, [r.get("q_filter_pass", np.nan) for r in run["rows"]], label=rule, color=line.get_color())
    axes[0].axhline(1 / (1 - gamma), color="k", ls=":", lw=1, label="1/(1-gamma)")
    axes[0].set(xlabel="pre-training updates", ylabel="mean over demo samples", title="critic values on demo states")
    axes[0].legend(fontsize=7)
    axes[1].set(xlabel="pre-training updates", ylim=(-0.03, 1.03),
                title="Q-filter pass rate: share of demo samples\nwith Q1(s, a_D) > Q1(s, pi(s))")
    axes[1].legend(fontsize=8)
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


def plot_q_along_demo(runs: dict[str, dict[str, Any]], episode: Any, gamma: float = 0.98):
    """After pre-training under each rule: Q1(s_t, a_t) along one held-out demo, beside the values the rule would
    give if the episode ended terminally at T (dotted) and the bootstrapped fixed point 1/(1-gamma)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.0), squeeze=False)
    for ax, (rule, run) in zip(axes[0], runs.items()):
        q_demo, q_pi = demo_q_values(run["trainer"].agent, episode)
        t = np.arange(len(q_demo))
        ax.plot(t, q_demo, label="Q1(s_t, a_D,t): demo action")
        ax.plot(t, q_pi, label="Q1(s_t, pi(s_t)): actor's action", ls="--")
        if rule in ("all_ones", "sparse_last"):
            ax.plot(t, demo_value_if_terminal(rule, len(q_demo), gamma), ls=":", color="k",
                    label="the rule's value if T were terminal")
        ax.axhline(1 / (1 - gamma), color="0.5", lw=0.8)
        ax.set(xlabel="step t of the held-out demo",
               title=f"{rule}: after {run['rows'][-1]['updates']} pre-training updates")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_rule_comparison(results: dict[str, list[RunResult]], keys: Sequence[str] = ("success_rate", "q_demo",
                                                                                       "q_filter_pass")):
    """Mean (line) and single seeds (thin) of each metric per demo-reward rule, against env steps."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(keys), figsize=(3.7 * len(keys), 3.0), squeeze=False)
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
        ax.legend(fontsize=7)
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


def plot_full_runs(runs: list[dict[str, Any]], keys: Sequence[str] = ("success_rate", "q_filter_pass")):
    """One row of panels per task: each metric against env steps, the mean over seeds (thick) and each seed (thin),
    one colour per method, labelled with the method's demo-reward rule."""
    import matplotlib.pyplot as plt

    from ddpgfd_core.config import make_config

    tasks = sorted({r["task"] for r in runs})
    fig, axes = plt.subplots(len(tasks), len(keys), figsize=(4.8 * len(keys), 3.0 * len(tasks)), squeeze=False)
    for row, task in zip(axes, tasks):
        for run in (r for r in runs if r["task"] == task):
            rule = make_config(run["method"]).replay.demo_reward
            seeds = sorted({int(x["seed"]) for x in run["rows"]})
            for ax, key in zip(row, keys):
                steps = sorted({x["env_steps"] for x in run["rows"]})
                values = [[x[key] for x in run["rows"] if x["env_steps"] == t and np.isfinite(x[key])] for t in steps]
                mean = [float(np.mean(v)) if v else np.nan for v in values]
                line, = ax.plot(steps, mean, lw=2, label=f"{run['method']} ({rule}), {run['obs']}, {len(seeds)} seeds")
                for seed in seeds:
                    mine = [x for x in run["rows"] if int(x["seed"]) == seed]
                    ax.plot([x["env_steps"] for x in mine], [x[key] for x in mine], lw=0.6, alpha=0.5,
                            color=line.get_color())
                ax.set(xlabel="env steps", title=f"{task}: {key}", ylim=(-0.03, 1.03))
                ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


# ==================================================================================================================
# Exercise checkers
# ==================================================================================================================
def _verdict(ok: bool, good: str, bad: str) -> bool:
    print(("Correct. " + good) if ok else ("Not yet. " + bad))
    return ok


def check_answer(answer: Any, expected: float, rtol: float = 1e-3, explain: str = "") -> bool | None:
    """Compare a number the reader computed with the expected one; ``None`` means not answered yet."""
    if answer is None:
        print("No answer yet: replace None with your number and run the cell again.")
        return None
    try:
        value = float(answer)
    except (TypeError, ValueError):
        print(f"Not yet. The answer should be a number, got {answer!r}.")
        return False
    return _verdict(bool(np.isclose(value, expected, rtol=rtol, atol=1e-9)), explain,
                    f"{value:g} is not right; {explain or 'try again.'}")


def check_function(fn: Callable[..., Any] | None, reference: Callable[..., Any], cases: Sequence[tuple],
                   name: str = "your function") -> bool | None:
    """Run ``fn`` and ``reference`` on every argument tuple in ``cases`` and report the first difference."""
    if fn is None:
        print(f"No answer yet: define {name} and pass it here.")
        return None
    for args in cases:
        try:
            got = fn(*args)
        except Exception as exc:  # noqa: BLE001 - the reader's code may raise anything
            return _verdict(False, "", f"{name}{args} raised {type(exc).__name__}: {exc}")
        want = reference(*args)
        if not np.allclose(np.asarray(got, float), np.asarray(want, float), rtol=1e-5, atol=1e-8):
            return _verdict(False, "", f"{name}{args} gave {got!r}, expected {want!r}.")
    return _verdict(True, f"{name} agrees with the reference on {len(cases)} cases.", "")


def check_demo_share(eps_demo: float | None, demo_episodes: Sequence[Any], agent_episodes: Sequence[Any],
                     alpha: float = 0.8, target: float = 0.5, tolerance: float = 0.05, seed: int = 0) -> bool | None:
    """Chapter 03's exercise: does ``eps_demo`` make demos ``target`` of the sampled transitions (exactly)?"""
    if eps_demo is None:
        print("No answer yet: replace None with your eps_D and run the cell again.")
        return None
    share = sampling_shares(demo_episodes, agent_episodes, alpha, float(eps_demo), batches=1, seed=seed)["exact"]
    return _verdict(abs(share - target) <= tolerance, f"eps_D = {eps_demo:g} gives a demo share of {share:.3f}.",
                    f"eps_D = {eps_demo:g} gives a demo share of {share:.3f}, not {target:g} +- {tolerance:g}.")


def discounted_return(rewards: Sequence[float], gamma: float) -> float:
    """R_0 = sum_i gamma^i r_i (the paper's return from t = 0); the reference for chapter 01's exercise."""
    return float(sum(gamma**i * r for i, r in enumerate(rewards)))


def sampling_probabilities(priorities: Sequence[float], alpha: float) -> np.ndarray:
    """P(i) = p_i^alpha / sum_k p_k^alpha (the paper's sampling rule); the reference for chapter 03's exercise."""
    p = np.asarray(priorities, float) ** alpha
    return p / p.sum()


__all__ = [
    "by_size", "check_answer", "check_demo_share", "check_function", "check_installation", "ddpg_config",
    "demo_file", "demo_q_values", "demo_reward_config", "demo_strip", "demo_value_if_terminal", "demo_with_stages",
    "discounted_return", "ENV_VAR", "execute_notebooks", "exploration_noise", "fraction_within", "frame_strip",
    "full_run_curves", "kuka_random_events", "kuka_stages_left", "notebook_paths", "open_jupyterlab",
    "people_camera", "plot_buffer_layout", "plot_demo_timeline", "plot_full_runs", "plot_noise", "plot_pretraining",
    "plot_q_along_demo", "plot_q_map", "plot_reward_visibility", "plot_rule_comparison", "plot_run",
    "plot_sampling_shares", "pretrain_on_demos", "print_checks", "q_value_map", "random_episodes",
    "random_walk_stages", "render_steps", "ROOT", "run_config", "run_size", "RunResult", "sampling_probabilities",
    "sampling_shares", "setup", "shipped_demo_path", "SIZES", "stage_starts", "StageLog", "task_pictures",
    "train_ddpg", "train_demo_reward", "visits_in_order",
]
