"""PointReach: a pure-NumPy goal-conditioned environment with the same interface as the Kuka envs.

A point mass moves in the square arena ``[-1, 1]^2`` (units: "metres" of a toy world) and must end the episode
within ``goal_threshold`` of a goal drawn uniformly in the arena. It exists so that the agent, the replay buffer and
the training loop can be tested in seconds and taught in a notebook cell of about a minute.

Interface (identical in shape to ``ddpgfd/KukaPickAndPlace-v0``)

- ``action_space``: ``Box(-1, 1, (action_dims,))``. Only the first two dimensions are meaningful: they move the
  point by ``max_step * a[:2]`` (clipped to the arena). Extra dimensions (``action_dims`` 4 or 5, to mirror the
  Kuka's ``(x, y, z, [rz,] gripper)`` layout) are accepted and ignored.
- observation ``Dict``:

  ==================  ==================  ==========================================================
  key                 shape, dtype        meaning
  ==================  ==================  ==========================================================
  ``observation``     (2,) float32        the point's position (the "robot" low-dim state)
  ``achieved_goal``   (2,) float32        the point's position
  ``desired_goal``    (2,) float32        the goal's position
  ``state``           (4,) float32        ``[point_x, point_y, goal_x, goal_y]`` (full state, for critics)
  ``image``           (S, S, 3) uint8     only with ``obs_mode="pixels"``: point red, goal green, S = image_size
  ==================  ==================  ==========================================================

- reward (Eq. 8 of the paper): 1 when ``||achieved_goal - desired_goal|| < goal_threshold``, else 0;
  ``compute_reward(achieved_goal, desired_goal, info)`` is batched over any leading axes.
- never terminated; truncated after ``horizon`` steps.
- ``info``: ``is_success`` (bool), ``object_pos``, ``gripper_pos`` (both the point), ``target_pos`` (the goal),
  each float32 (3,) with z = 0: the detection-loss targets.
- ``reset(seed=s)`` makes the episode a pure function of ``s`` and the actions taken.

``state_goal_slice`` tells HER relabelling where the desired goal sits inside ``state``.
``scripted_action(obs)`` is a demonstrator and ``collect_demos`` records demo episodes with it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ddpgfd_core.envs.episode import Episode, FunctionPolicy, record_episode
from ddpgfd_core.envs import OBS_MODES


class PointReachEnv(gym.Env):
    """Point-mass reaching in the plane with a sparse reward (see module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    state_goal_slice = slice(2, 4)

    def __init__(
        self,
        action_dims: int = 2,
        obs_mode: str = "state",
        image_size: int = 16,
        horizon: int = 20,
        max_step: float = 0.2,
        goal_threshold: float = 0.1,
        render_mode: str | None = None,
    ) -> None:
        """Create the env.

        Args:
            action_dims: action dimensions (>= 2); only the first two move the point.
            obs_mode: ``"state"`` or ``"pixels"`` (adds ``image``).
            image_size: side of the square image in pixels (>= 8).
            horizon: steps per episode (truncation), >= 1.
            max_step: arena units moved per unit action, > 0.
            goal_threshold: success radius in arena units, > 0.
        """
        if int(action_dims) != action_dims or action_dims < 2:
            raise ValueError(f"action_dims={action_dims!r} is not allowed; PointReach needs an integer >= 2.")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode={obs_mode!r} is not allowed; use 'state' or 'pixels'.")
        if int(image_size) != image_size or image_size < 8:
            raise ValueError(f"image_size={image_size!r} is not allowed; use an integer >= 8.")
        if int(horizon) != horizon or horizon < 1:
            raise ValueError(f"horizon={horizon!r} is not allowed; use an integer >= 1.")
        if not max_step > 0:
            raise ValueError(f"max_step={max_step!r} is not allowed; use a positive number.")
        if not goal_threshold > 0:
            raise ValueError(f"goal_threshold={goal_threshold!r} is not allowed; use a positive number.")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not allowed; use None or 'rgb_array'.")
        self.action_dims = int(action_dims)
        self.obs_mode = obs_mode
        self.image_size = int(image_size)
        self.horizon = int(horizon)
        self.max_step = float(max_step)
        self.goal_threshold = float(goal_threshold)
        self.render_mode = render_mode

        self.action_space = spaces.Box(-1.0, 1.0, (self.action_dims,), np.float32)
        box = lambda n: spaces.Box(-1.0, 1.0, (n,), np.float32)  # noqa: E731
        obs_spaces: dict[str, spaces.Space] = {
            "observation": box(2),
            "achieved_goal": box(2),
            "desired_goal": box(2),
            "state": box(4),
        }
        if obs_mode == "pixels":
            obs_spaces["image"] = spaces.Box(0, 255, (self.image_size, self.image_size, 3), np.uint8)
        self.observation_space = spaces.Dict(obs_spaces)
        self._pos = np.zeros(2, np.float64)
        self._goal = np.zeros(2, np.float64)
        self._t = 0

    # --- gymnasium API -------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._pos = self.np_random.uniform(-1.0, 1.0, 2)
        self._goal = self.np_random.uniform(-1.0, 1.0, 2)
        self._t = 0
        obs = self._obs()
        return obs, self._info(obs)

    def step(self, action: np.ndarray):
        raw = np.asarray(action)
        # numbers (not booleans) of the action space's shape: a (2, 2) array for a 4-D space is not an action
        if raw.dtype.kind not in "iuf" or raw.shape not in ((self.action_dims,), (1, self.action_dims)) \
                or not np.all(np.isfinite(raw)):
            raise ValueError(f"action must be {self.action_dims} finite numbers in [-1, 1], got {action!r}.")
        a = np.clip(raw.astype(np.float64).reshape(-1)[:2], -1.0, 1.0)
        self._pos = np.clip(self._pos + self.max_step * a, -1.0, 1.0)
        self._t += 1
        obs = self._obs()
        info = self._info(obs)
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        return obs, reward, False, self._t >= self.horizon, info

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None) -> np.ndarray:
        """Sparse reward of Eq. 8, batched over leading axes: (..., 2), (..., 2) -> (...,) float32 in {0, 1}."""
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return (d < self.goal_threshold).astype(np.float32)

    def render(self) -> np.ndarray:
        return self._image()

    # --- helpers -------------------------------------------------------------------------------------------
    def _obs(self) -> dict[str, np.ndarray]:
        pos = self._pos.astype(np.float32)
        goal = self._goal.astype(np.float32)
        obs = {
            "observation": pos.copy(),
            "achieved_goal": pos.copy(),
            "desired_goal": goal.copy(),
            "state": np.concatenate([pos, goal]),
        }
        if self.obs_mode == "pixels":
            obs["image"] = self._image()
        return obs

    def _info(self, obs: dict[str, np.ndarray]) -> dict[str, Any]:
        pad = lambda v: np.array([v[0], v[1], 0.0], np.float32)  # noqa: E731
        success = bool(self.compute_reward(obs["achieved_goal"], obs["desired_goal"]) > 0)
        return {
            "is_success": success,
            "object_pos": pad(self._pos),
            "gripper_pos": pad(self._pos),
            "target_pos": pad(self._goal),
        }

    def _pixel(self, xy: np.ndarray) -> tuple[int, int]:
        s = self.image_size
        col = int(np.clip((xy[0] + 1.0) / 2.0 * s, 0, s - 1))
        row = int(np.clip((1.0 - xy[1]) / 2.0 * s, 0, s - 1))
        return row, col

    def _image(self) -> np.ndarray:
        """(S, S, 3) uint8: grey background, goal a green 3x3 square, point a red 2x2 square (drawn on top)."""
        s = self.image_size
        img = np.full((s, s, 3), 40, np.uint8)
        r, c = self._pixel(self._goal)
        img[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = (0, 200, 0)
        r, c = self._pixel(self._pos)
        img[r : r + 2, c : c + 2] = (230, 30, 30)
        return img


def scripted_action(obs: dict[str, np.ndarray], max_step: float = 0.2, action_dims: int = 2) -> np.ndarray:
    """Demonstrator: move straight to the goal, slowing down on arrival. Returns (action_dims,) float32 in [-1, 1]."""
    delta = (obs["desired_goal"] - obs["achieved_goal"]).astype(np.float64) / max_step
    norm = np.linalg.norm(delta)
    if norm > 1.0:
        delta = delta / norm
    a = np.zeros(action_dims, np.float32)
    a[:2] = delta
    return a


PointDemoEpisode = Episode
"""PointReach demos are ``ddpgfd_core.envs.episode.Episode`` objects (T steps, T+1 observations): ``obs`` holds
``observation``, ``achieved_goal``, ``desired_goal``, ``state``, ``object_pos``, ``gripper_pos``, ``target_pos``
each shaped (T+1, ...), and ``image`` (T+1, S, S, 3) uint8 in pixel mode."""


def collect_demos(
    n: int, seed: int, env_kwargs: dict[str, Any] | None = None, noise: float = 0.0
) -> list[Episode]:
    """Record ``n`` scripted demos on seeds ``seed, seed+1, ...`` (optional Gaussian action ``noise``, std), with
    ``episode.record_episode``; the observations keep their dtypes (images stay uint8)."""
    env = PointReachEnv(**(env_kwargs or {}))
    rng = np.random.default_rng(seed)

    def act(obs: dict[str, np.ndarray]) -> np.ndarray:
        a = scripted_action(obs, env.max_step, env.action_dims)
        if noise > 0:
            a = np.clip(a + rng.normal(0.0, noise, a.shape), -1, 1).astype(np.float32)
        return a

    return [record_episode(env, FunctionPolicy(act), seed + i, keys=None, dtype=None) for i in range(n)]


__all__ = ["PointReachEnv", "PointDemoEpisode", "collect_demos", "scripted_action"]
