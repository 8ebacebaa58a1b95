"""What a run is made of, built from its configuration: envs, agent, replay buffer and demos (``build_run``).

``Trainer`` (``ddpgfd_core.run.trainer``) receives these parts; the book's demo pre-training uses them without a run
folder. The seeds of a run are fixed here too: training episodes reset with seeds drawn from the run's generator
in [0, ``EVAL_SEED_BASE``); evaluation episodes use ``evaluation_seeds`` (>= ``EVAL_SEED_BASE``, disjoint);
PointReach demos use seeds from ``DEMO_SEED_BASE``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ddpgfd_core  # noqa: F401  (registers the envs)
from ddpgfd_core.algo.agent import Agent, AgentSpec
from ddpgfd_core.run.checkpoints import CheckpointError
from ddpgfd_core.presets import RunConfig
from ddpgfd_core.run.demos import REPLAY_ATOL, DemoFileError, load_demos, replayed_with_images
from ddpgfd_core.envs import TOY_ENV_IDS
from ddpgfd_core.envs.toy import collect_demos
from ddpgfd_core.algo.replay import Episode, PrioritizedReplay, episode_from_demo, first_success_step
from ddpgfd_core.run.runs import file_sha256

EVAL_SEED_BASE = 1_000_000_000
"""Evaluation seeds start here; training episode seeds are drawn below it."""
DEMO_SEED_BASE = 2_000_000_000
"""PointReach demos are recorded on seeds DEMO_SEED_BASE, DEMO_SEED_BASE + 1, ..."""


def evaluation_seeds(seed: int, episodes: int) -> list[int]:
    """The episode seeds of evaluation ``seed``: ``EVAL_SEED_BASE + 100_000 * seed + i`` for i < ``episodes``
    (disjoint from training seeds, which lie below ``EVAL_SEED_BASE``)."""
    return [EVAL_SEED_BASE + 100_000 * seed + i for i in range(episodes)]


def make_env(config: RunConfig) -> gym.Env:
    """The run's env: ``gymnasium.make(config.env.env_id, action_dims=..., obs_mode=..., [image_size=...])``; keyword
    arguments the env does not take (``env_kwargs``) raise ``ValueError``."""
    try:
        return gym.make(config.env.env_id, disable_env_checker=True, **config.env.make_kwargs())
    except TypeError as exc:
        raise ValueError(f"env_kwargs={config.env.env_kwargs!r} is not allowed for the {config.env.task} env "
                         f"({exc}).") from None


def default_demo_path(task: str, action_dims: int) -> Path:
    """Where a Kuka task's demo file is looked for when ``demo_path`` is empty: ``data/demos/<task>_<A>d.npz``
    under the current directory, else under the repository that holds this package."""
    name = Path("data/demos") / f"{task}_{action_dims}d.npz"
    repo = Path(__file__).resolve().parents[2] / name
    return name if name.exists() or not repo.exists() else repo


def demo_file(config: RunConfig) -> Path | None:
    """The demo file a run reads (``demo_path``, else ``default_demo_path``), or None when it reads none (no demos,
    or PointReach, whose demos are scripted in memory)."""
    if config.train.demo_episodes == 0 or config.env.task in TOY_ENV_IDS:
        return None
    return Path(config.train.demo_path or default_demo_path(config.env.task, config.env.action_dims))


def load_demo_episodes(config: RunConfig, with_images: bool = True) -> list[Episode]:
    """The run's demo episodes (``demo_episodes`` of them, failures dropped if asked), images for pixel runs."""
    n = config.train.demo_episodes
    if n == 0:
        return []
    pixels = config.env.obs == "pixels"
    if config.env.task in TOY_ENV_IDS:
        kwargs = config.env.make_kwargs()
        if not (pixels and with_images):  # no images needed: record the cheaper state observations
            kwargs["obs_mode"] = "state"
            kwargs.pop("image_size", None)
        raw = collect_demos(n, DEMO_SEED_BASE, kwargs)
        episodes = [episode_from_demo(d) for d in raw]
    else:
        path = demo_file(config)
        assert path is not None
        if not path.exists() and not config.train.demo_path:  # the shipped demos: in a clone, not in the package
            raise DemoFileError(f"the shipped demo file {str(path)!r} is not in the current folder or beside the "
                                f"package; run from a clone of the repository, or record one with ddpgfd demos "
                                f"--task {config.env.task} --action-dims {config.env.action_dims} --episodes "
                                f"{config.train.demo_episodes} --seed 0 --out {path} (or set demo_episodes=0).")
        if not path.exists():
            raise DemoFileError(f"demo file {str(path)!r} does not exist; pass demo_path=<file written by "
                                f"ddpgfd_core.run.demos> or set demo_episodes=0.")
        demo_set = load_demos(str(path))
        task = demo_set.env_kwargs.get("task", config.env.task)
        if task != config.env.task:
            raise DemoFileError(f"demo file {str(path)!r} holds {task} demos; this run's task is {config.env.task}, "
                                f"so pass a demo file recorded for it.")
        dims = demo_set.env_kwargs.get("action_dims", config.env.action_dims)
        if dims != config.env.action_dims:
            raise ValueError(f"demo file {str(path)!r} holds {dims}-D actions; this run uses "
                             f"action_dims={config.env.action_dims}.")
        episodes, drifted = [], []
        for i, d in enumerate(demo_set.episodes[:n]):
            images = None
            if pixels and with_images:  # images come from a replay; where it leaves the stored states, take it whole
                d, images, drift = replayed_with_images(demo_set, i, config.env.image_size)
                if drift > REPLAY_ATOL:
                    drifted.append(drift)
            episodes.append(episode_from_demo(d, images))
        if drifted:
            warnings.warn(f"{len(drifted)} of {len(episodes)} demo episodes of {str(path)!r} replay up to "
                          f"{max(drifted):.2e} away from their stored states on this machine, so the run stores "
                          f"their replays (states, images and rewards of one trajectory) instead.", stacklevel=2)
    if config.train.drop_failed_demos:
        episodes = [e for e in episodes if e.success]
        if not episodes:
            raise ValueError(f"none of the {n} demo episodes succeeded, so none is left after dropping failures.")
    return episodes


def demo_reset_choices(demo: Episode, train: Any) -> int:
    """How many prefix lengths a demo reset may replay from ``demo`` (drawn uniformly from [0, choices)): the demo's
    whole length T, or with ``train.demo_reset_before_success`` only up to ``demo_reset_margin`` steps before the
    demo's first rewarded action t_s, i.e. t_s - margin + 1 choices (at least 1: the demo's initial state)."""
    if not train.demo_reset_before_success:
        return len(demo)
    first = first_success_step(demo.rewards)
    last_ok = (len(demo) - 1 if first is None else first) - train.demo_reset_margin
    return max(1, min(len(demo), last_ok + 1))


@dataclass
class RunParts:
    """The objects a run trains with (what ``Trainer`` receives): the training and evaluation envs, the agent and
    its spec, the replay buffer, the demo episodes and the sha256 of the demo file they came from."""

    env: gym.Env
    eval_env: gym.Env
    spec: AgentSpec
    agent: Agent
    replay: PrioritizedReplay
    demos: list[Episode] = field(default_factory=list)
    demo_sha256: str | None = None

    def close(self) -> None:
        """Close both envs."""
        self.env.close()
        self.eval_env.close()


def demo_resets(config: RunConfig) -> bool:
    """The run resets some episodes to demo states (``demo_reset_start`` or ``demo_reset_end`` > 0)."""
    return config.train.demo_reset_start > 0 or config.train.demo_reset_end > 0


PIXEL_CAPACITY = 50_000
"""The agent region of a pixel run whose ``capacity`` is 0 and whose encoder learns end to end: each slot holds a 12 KB
image, so the whole of a 2e5-step run would take 2.5 GB of memory and of every checkpoint. With a frozen encoder a slot
holds 256 features (1 KB), and the whole run fits as in state mode."""


def replay_capacity(config: RunConfig) -> int:
    """Agent-region slots of the run: ``replay.capacity``, or for 0 the whole run (state runs: ``train.steps`` plus
    a tenth, since an episode of T steps takes T + 1 slots, so nothing is overwritten while episodes last >= 10
    steps, and so pixel runs with a frozen encoder; pixel runs that store images: ``PIXEL_CAPACITY``)."""
    if config.replay.capacity > 0:
        return config.replay.capacity
    if config.env.obs == "pixels" and config.agent.encoder != "frozen":
        return PIXEL_CAPACITY
    return config.train.steps + config.train.steps // 10 + 1


def build_run(config: RunConfig, *, resuming: bool = False, started_with: str | None = None) -> RunParts:
    """The parts of a run configured by ``config``, built in a fixed order (so a seed gives the same networks).

    A new run's demos (with images for pixel runs) are in the replay buffer and the agent's normalisers have seen
    them; with a frozen encoder (``AgentConfig.encoder``) the buffer stays empty until the trainer has trained and
    frozen it, and the demos keep their images, on resume too (the trainer stores their features then). A resumed one (``resuming``) gets empty parts to load a checkpoint into, and its demos (without images)
    only when it resets to demo states, from the very file it started with: ``started_with``, the sha256 its
    checkpoint recorded, must match (a regenerated file would silently change where resets start)."""
    seed = config.train.seed
    env, eval_env = make_env(config), make_env(config)
    spec = AgentSpec.for_run(env, config)
    agent = Agent(config.agent, spec, seed)
    unwrapped, r = env.unwrapped, config.replay
    replay = PrioritizedReplay(
        replay_capacity(config), config.agent.gamma, np.random.default_rng([seed, 2]), spec.obs_keys, n_step=r.n_step,
        alpha=r.alpha, prioritized=r.prioritized, demo_reward=r.demo_reward, her_k=r.her_k,
        compute_reward=getattr(unwrapped, "compute_reward", None),
        state_goal_slice=getattr(unwrapped, "state_goal_slice", None), demo_fraction=r.demo_fraction,
    )
    resets = demo_resets(config)
    path = demo_file(config)
    sha = file_sha256(str(path)) if path is not None and path.exists() else None
    if resets and started_with is not None and started_with != sha:
        raise CheckpointError(f"the demo file {str(path)!r} has changed since this run started (sha256 "
                              f"{started_with[:12]}..., now {str(sha)[:12]}...); restore that file to resume the "
                              f"run, or start a new one.")
    frozen = spec.features > 0  # the replay keeps encoder features: demos go in once the encoder is trained
    demos = load_demo_episodes(config, with_images=True) if not resuming or frozen else \
        load_demo_episodes(config, with_images=False) if resets else []
    eval_seeds = set(evaluation_seeds(seed, config.train.eval_episodes))
    clash = [e.seed for e in demos if e.seed in eval_seeds]
    if clash:
        raise ValueError(f"demo seed {clash[0]} is also an evaluation seed of this run; record the demos with "
                         f"another seed or train with another seed.")
    if not resuming:
        if not frozen:  # a frozen encoder's run stores its demos after detection pre-training (``Trainer``)
            replay.add_demos(demos)
        for e in demos:
            agent.observe(e.obs)
    return RunParts(env=env, eval_env=eval_env, spec=spec, agent=agent, replay=replay, demos=demos, demo_sha256=sha)


__all__ = ["DEMO_SEED_BASE", "EVAL_SEED_BASE", "RunParts", "build_run", "default_demo_path", "demo_file",
           "demo_reset_choices", "demo_resets", "evaluation_seeds", "load_demo_episodes", "make_env"]
