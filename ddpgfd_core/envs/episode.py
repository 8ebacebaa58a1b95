"""One episode type and one way of recording it, for every producer of episodes in the library.

* ``Episode``: T steps, T + 1 observations (the reset observation, then one per step). Demonstrations, PointReach
  demos, the book's random rollouts and the training loop's own episodes are all this type, and the replay buffer
  stores it.
* ``EpisodeRecorder``: turns ``reset`` / ``step`` results into an ``Episode`` row by row. The training loop feeds it
  one env step at a time (it updates the networks between steps); ``record_episode`` feeds it a whole episode of a
  policy. Both therefore keep exactly the same rows, in the same dtypes.

Which rows are kept: ``keys`` names the observation entries and the ``info`` entries to keep (those in
``info_keys`` are read from ``info``, the others from the observation); ``dtype`` casts each kept row (``None``
keeps it as it comes, e.g. a uint8 image).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

OBS_KEYS: tuple[str, ...] = (
    "observation",
    "achieved_goal",
    "desired_goal",
    "state",
    "object_pos",
    "gripper_pos",
    "target_pos",
)
"""What a demo file stores per step: the goal-env observation, the full state and the detection targets."""
INFO_KEYS: tuple[str, ...] = ("object_pos", "gripper_pos", "target_pos")
"""Rows read from the env's ``info`` (the positions the detection head learns), not from the observation."""


@dataclass(kw_only=True)
class Episode:
    """One recorded episode: T steps, T + 1 observations.

    ``obs``: key -> (T+1, ...) array (``observation``, ``achieved_goal``, ``desired_goal``, ``state``, optionally
    ``image`` (uint8), and the detection targets ``object_pos``, ``gripper_pos``, ``target_pos`` from ``info``).
    ``actions`` (T, A) float32; ``rewards`` (T,) float32, the env's sparse reward (Eq. 8) unless relabelled.
    ``terminated``: the last step ended the episode by ``terminated`` (never for the Kuka envs unless the object
    left the table; the time limit is truncation, not this). ``success``: ``info["is_success"]`` at the last step.
    ``seed``: the ``reset(seed=...)`` that started it, where one did (demos: so that a demo state can be replayed).
    ``extras``: anything else a producer attaches (never stored in demo files).
    """

    obs: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool = False
    success: bool = False
    seed: int | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.actions.shape[0])


class EpisodeRecorder:
    """Records one episode row by row: ``start(obs, info)``, then ``step(action, obs, reward, info)`` per env step,
    then ``finish(...)`` -> ``Episode``.

    ``info_default``: the value of an ``info_keys`` row that ``info`` lacks (``None``: a missing one is an error).
    ``rows``, ``actions`` and ``rewards`` are plain lists, so the training loop can checkpoint an episode in progress
    and ``resume`` it later.
    """

    def __init__(self, keys: Sequence[str], info_keys: Sequence[str] = INFO_KEYS, *, dtype: Any = np.float32,
                 info_dtype: Any = np.float32, info_default: np.ndarray | None = None) -> None:
        self.keys, self.info_keys = list(keys), tuple(info_keys)
        self.dtype, self.info_dtype, self.info_default = dtype, info_dtype, info_default
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in self.keys}
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []

    def resume(self, rows: dict[str, list[np.ndarray]], actions: list[np.ndarray], rewards: list[float]) -> "EpisodeRecorder":
        """Go on recording an episode whose rows so far are ``rows``, ``actions``, ``rewards`` (kept, not copied)."""
        missing = [k for k in self.keys if k not in rows]
        if rows and missing:
            raise ValueError(f"the episode in progress has no rows for {missing}, so it was recorded with other keys.")
        self.rows = rows if rows else {k: [] for k in self.keys}
        self.actions, self.rewards = actions, rewards
        return self

    def _keep(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        for k in self.keys:
            if k in self.info_keys:
                value = info[k] if self.info_default is None else info.get(k, self.info_default)
                dtype = self.info_dtype
            else:
                value, dtype = obs[k], self.dtype
            self.rows[k].append(np.array(value, dtype=dtype, copy=True))

    def start(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """The reset observation (row 0); forgets anything recorded before."""
        self.rows = {k: [] for k in self.keys}
        self.actions, self.rewards = [], []
        self._keep(obs, info)

    def step(self, action: np.ndarray, obs: dict[str, np.ndarray], reward: float, info: dict[str, Any]) -> None:
        """One env step: the action taken, then the observation, reward and info the env answered with."""
        self.actions.append(np.asarray(action, dtype=np.float32))
        self.rewards.append(float(reward))
        self._keep(obs, info)

    def __len__(self) -> int:
        return len(self.actions)

    def finish(self, *, terminated: bool, success: bool, seed: int | None = None) -> Episode:
        """The recorded episode (at least one step must have been recorded)."""
        if not self.actions:
            raise ValueError("no step was recorded, so there is no episode to finish.")
        return Episode(obs={k: np.stack(v) for k, v in self.rows.items()}, actions=np.stack(self.actions),
                       rewards=np.asarray(self.rewards, dtype=np.float32), terminated=bool(terminated),
                       success=bool(success), seed=None if seed is None else int(seed))


class FunctionPolicy:
    """A policy (``act(obs)``) from a function of the observation, e.g. random or scripted actions."""

    def __init__(self, act: Callable[[dict[str, np.ndarray]], np.ndarray]) -> None:
        self.act = act


def record_episode(env: Any, policy: Any, seed: int, keys: Sequence[str] | None = OBS_KEYS,
                   info_keys: Sequence[str] = INFO_KEYS, dtype: Any = np.float32) -> Episode:
    """Run ``policy`` for one episode from ``env.reset(seed=seed)`` and record it with an ``EpisodeRecorder``: the
    rollout of demos, PointReach demos and the book's random episodes (the training loop drives the same recorder
    one step at a time, between its updates).

    ``policy`` has ``act(obs)`` (and ``reset()``, called after the env's reset, if it has one). ``keys=None``: every
    key of the observation, then ``info_keys``. ``dtype`` (None: as they come) applies to every kept row."""
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    if keys is None:
        keys = [*obs, *info_keys]
    recorder = EpisodeRecorder(keys, info_keys, dtype=dtype, info_dtype=dtype)
    recorder.start(obs, info)
    done = terminated = False
    while not done:
        action = policy.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        recorder.step(action, obs, reward, info)
        done = terminated or truncated
    return recorder.finish(terminated=terminated, success=bool(info["is_success"]), seed=seed)


__all__ = ["INFO_KEYS", "OBS_KEYS", "Episode", "EpisodeRecorder", "FunctionPolicy", "record_episode"]
