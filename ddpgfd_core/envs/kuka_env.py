"""The Gymnasium environment that joins the simulator, the Kuka robot, a task and the camera.

Make it through Gymnasium (``import ddpgfd_core`` registers the ids)::

    env = gymnasium.make("ddpgfd/KukaPickAndPlace-v0", action_dims=5, obs_mode="pixels", image_size=64)

**Actions** are ``Box(-1, 1)`` of 4 dims ``(dx, dy, dz, gripper)`` or 5 dims ``(dx, dy, dz, d_rz, gripper)``:

* ``dx, dy, dz``: the TCP moves by ``action * MAX_MOVE`` (0.025 m) per step from its *measured* position, clipped
  to the workspace box ``WORKSPACE_LOW``..``WORKSPACE_HIGH``;
* ``d_rz`` (5-D only): the gripper's yaw turns by ``action * MAX_TURN`` (0.2 rad) per step from its measured yaw,
  within +-(pi/2 + 0.35); with 4-D actions the yaw stays at 0;
* ``gripper``: the finger target, -1 fully closed to +1 fully open (absolute, not incremental).

Each step lasts ``substeps`` physics steps of 1/240 s (10 by default: a 24 Hz control rate, close to panda-gym's
25 Hz).

**Observations** follow the goal-env convention, a Dict with

* ``observation`` (15,): the robot's own state, what the paper's actor sees besides the image (arm joint angles,
  TCP position and velocity, gripper yaw, finger opening; see :class:`~ddpgfd_core.envs.robot.KukaRobot`);
* ``achieved_goal`` / ``desired_goal`` (3,) or (6,) for stacking;
* ``state``: the full low-dimensional state the critics see: ``observation``, then per object its position,
  quaternion, linear and angular velocity (13) and its position relative to the TCP (3), then for irregular objects
  their extent from the centre of mass along the world axes (6, ``Task.shape_features``), then ``desired_goal``;
* ``image`` (only with ``obs_mode="pixels"``): ``image_size`` x ``image_size`` x 3 uint8 from a fixed camera that
  sees the arm, the objects and the goal marker.

**Reward** (Eq. 8): 1.0 when the object is within 3 cm of its goal, else 0.0; ``compute_reward`` gives the same
over a leading batch axis. ``info`` carries ``is_success`` and the detection-loss targets ``object_pos``,
``gripper_pos`` (the TCP) and ``target_pos`` (the object's goal), plus ``object_lost``.

**Episodes** never terminate on success: they are truncated after the task's ``horizon`` steps (50 for
pick-and-place and irregular objects, 70 for stacking). The paper scores the object's position when the rollout
ends, a goal in the air must be held, and a fixed horizon keeps hindsight relabelling simple. An episode
*terminates* early, with ``info["object_lost"] = True``, if an object leaves the table: no reward can follow, so
it is an absorbing end of value 0, not a time limit to bootstrap through (``lost_terminal=False``: truncated, as
before).

**Seeding** goes only through ``reset(seed=...)``: the same seed and actions give the same episode bit for bit,
whatever the env did before (the world is restored from a saved start state at every reset, and the simulator
sorts contact pairs, see ``envs/sim.py``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ddpgfd_core.envs import ACTION_DIMS, OBS_MODES
from ddpgfd_core.envs.robot import FINGER_OPEN, ROBOT_OBS, KukaRobot
from ddpgfd_core.envs.sim import BulletSim, CameraSpec
from ddpgfd_core.envs.tasks.base import Task, goal_reached
from ddpgfd_core.envs.tasks.elongated import ElongatedPickAndPlaceTask
from ddpgfd_core.envs.tasks.irregular import IrregularPickAndPlaceTask
from ddpgfd_core.envs.tasks.pick_and_place import PickAndPlaceTask
from ddpgfd_core.envs.tasks.stack import StackTask

#: Largest TCP displacement per step (m) and yaw change per step (rad).
MAX_MOVE: float = 0.025
MAX_TURN: float = 0.2
#: The TCP is kept inside this box (m, world frame; the table top is z = 0).
WORKSPACE_LOW: np.ndarray = np.array([0.38, -0.25, 0.03])
WORKSPACE_HIGH: np.ndarray = np.array([0.75, 0.25, 0.40])
#: Physics steps per control step (each 1/240 s).
DEFAULT_SUBSTEPS: int = 10

TASKS: dict[str, type[Task]] = {
    "pick_and_place": PickAndPlaceTask,
    "stack": StackTask,
    "irregular": IrregularPickAndPlaceTask,
    "elongated": ElongatedPickAndPlaceTask,
}
TABLE_URDF = "table/table.urdf"
TABLE_POSITION = (0.5, 0.0, -0.626)  # puts the table top at z = 0
GOAL_RGBA = (0.1, 0.8, 0.2, 0.9)
GOAL_MARKER_RADIUS = 0.02


class KukaGoalEnv(gym.Env):
    """Kuka manipulation with sparse reward; see the module docstring for spaces, reward and episodes.

    Args:
        task: ``"pick_and_place"``, ``"stack"``, ``"irregular"`` or ``"elongated"`` (a controlled set of bars and
            capsules wider than the open fingers, at a random yaw: where 5-D actions must matter).
        action_dims: 4 (dx, dy, dz, gripper) or 5 (adds the gripper's yaw rate; the default, as in every config).
        obs_mode: ``"state"`` or ``"pixels"`` (adds ``image``).
        image_size: side (pixels) of the square observation image, 8 to 512.
        render_mode: ``None`` or ``"rgb_array"`` (a larger, shadowed picture for people).
        render_size: (width, height) of the ``render()`` picture.
        substeps: physics steps of 1/240 s per control step.
        camera: the observation camera (also used by ``render``).
        **task_kwargs: passed to the task (``air_goal_prob``, ``object_yaw_range``, ``split``, ``object_scale``, ``shapes``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 24}

    def __init__(
        self,
        task: str = "pick_and_place",
        action_dims: int = 5,
        obs_mode: str = "state",
        image_size: int = 64,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 360),
        substeps: int = DEFAULT_SUBSTEPS,
        camera: CameraSpec | None = None,
        lost_terminal: bool = True,
        **task_kwargs: Any,
    ) -> None:
        if task not in TASKS:
            raise ValueError(f"Unknown task {task!r}; choose one of {sorted(TASKS)}.")
        if action_dims not in ACTION_DIMS:
            raise ValueError(f"action_dims must be 4 or 5, got {action_dims!r}.")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}.")
        if not isinstance(image_size, (int, np.integer)) or not 8 <= image_size <= 512:
            raise ValueError(f"image_size must be an integer from 8 to 512 pixels, got {image_size!r}.")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}.")
        if not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}.")
        self.task_name = task
        self.action_dims = int(action_dims)
        self.obs_mode = obs_mode
        self.image_size = int(image_size)
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.substeps = int(substeps)
        if not isinstance(lost_terminal, bool):
            raise ValueError(f"lost_terminal must be True or False, got {lost_terminal!r}.")
        self.lost_terminal = lost_terminal
        self.camera = camera or CameraSpec()
        self.task: Task = TASKS[task](**task_kwargs)
        self.horizon = self.task.horizon

        self.sim = BulletSim()
        self.sim.load_urdf(TABLE_URDF, TABLE_POSITION, fixed=True)
        self.robot = KukaRobot(self.sim)
        self.task.load(self.sim)
        self._marker = self.sim.add_marker(GOAL_MARKER_RADIUS, GOAL_RGBA)
        self.robot.reset()
        self._start_state = self.sim.save_state()

        n_obj = max(self.task.n_objects, 1)
        goal_dim = self.task.goal_dim
        state_dim = KukaRobot.OBS_DIM + 16 * n_obj + self.task.shape_dim + goal_dim
        #: Where ``desired_goal`` sits inside ``state`` (its last entries): hindsight relabelling rewrites it there.
        self.state_goal_slice = slice(-goal_dim, None)
        vec = lambda n: spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)  # noqa: E731
        obs_spaces: dict[str, spaces.Space] = {
            "observation": vec(KukaRobot.OBS_DIM),
            "achieved_goal": vec(goal_dim),
            "desired_goal": vec(goal_dim),
            "state": vec(state_dim),
        }
        if obs_mode == "pixels":
            obs_spaces["image"] = spaces.Box(0, 255, shape=(self.image_size, self.image_size, 3), dtype=np.uint8)
        self.observation_space = spaces.Dict(obs_spaces)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.action_dims,), dtype=np.float32)
        self._steps = 0

    # ------------------------------------------------------------------------------------------ API
    def _check_open(self) -> None:
        if getattr(self, "sim", None) is None:
            raise RuntimeError("this KukaGoalEnv is closed; make a new one with gymnasium.make(...) to go on.")

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict[str, np.ndarray], dict]:
        self._check_open()
        super().reset(seed=seed)
        self.task.remove_episode_bodies(self.sim)
        self.sim.restore_state(self._start_state)
        self.robot.reset()
        self.task.reset(self.sim, self.np_random)
        self.sim.set_pose(self._marker, self.task.target_position(), np.array([0.0, 0.0, 0.0, 1.0]))
        self._steps = 0
        obs = self._observation()
        return obs, self._info(obs, lost=False)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        self._check_open()
        raw = np.asarray(action)
        # numbers (not booleans) of the action space's shape: a (2, 2) array for a 4-D space is not an action
        if raw.dtype.kind not in "iuf" or raw.shape not in ((self.action_dims,), (1, self.action_dims)) \
                or not np.all(np.isfinite(raw)):
            raise ValueError(f"action must be {self.action_dims} finite numbers in [-1, 1], got {action!r}.")
        a = np.clip(raw.astype(np.float64).reshape(-1), -1.0, 1.0)
        tcp = self.robot.tcp_position()
        target = np.clip(tcp + a[:3] * MAX_MOVE, WORKSPACE_LOW, WORKSPACE_HIGH)
        yaw = self.robot.gripper_yaw() + a[3] * MAX_TURN if self.action_dims == 5 else 0.0
        finger = FINGER_OPEN * 0.5 * (a[-1] + 1.0)
        self.robot.apply(target, yaw, finger)
        self.sim.step(self.substeps)
        self._steps += 1

        obs = self._observation()
        lost = self.task.is_lost(self.sim)
        info = self._info(obs, lost)
        reward = float(goal_reached(obs["achieved_goal"], obs["desired_goal"]))
        terminated = lost and self.lost_terminal  # absorbing: no reward can follow, so nothing to bootstrap
        truncated = self._steps >= self.horizon or (lost and not self.lost_terminal)
        return obs, reward, terminated, truncated, info

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None) -> np.ndarray:
        """Eq. 8 over a leading batch axis: float32 array of 1.0 (within 3 cm) and 0.0 (``info`` is unused)."""
        return goal_reached(achieved_goal, desired_goal)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        self._check_open()
        width, height = self.render_size
        return self.sim.render(self.camera, width, height, shadows=True)

    def close(self) -> None:
        if getattr(self, "sim", None) is not None:
            self.sim.close()
            self.sim = None  # type: ignore[assignment]

    # -------------------------------------------------------------------------------------- helpers
    def _observation(self) -> dict[str, np.ndarray]:
        robot = self.robot.observation()
        tcp = robot[ROBOT_OBS["tcp_pos"]]
        objects = self.task.object_states(self.sim)
        rel = [objects[13 * i : 13 * i + 3] - tcp for i in range(self.task.n_objects)]
        goal = self.task.goal
        obs = {
            "observation": robot.astype(np.float32),
            "achieved_goal": self.task.achieved_goal(self.sim).astype(np.float32),
            "desired_goal": goal.astype(np.float32),
            "state": np.concatenate([robot, objects, *rel, self.task.shape_features(self.sim), goal]).astype(
                np.float32),
        }
        if self.obs_mode == "pixels":
            obs["image"] = self.sim.render(self.camera, self.image_size, self.image_size)
        return obs

    def _info(self, obs: dict[str, np.ndarray], lost: bool) -> dict[str, Any]:
        return {
            "is_success": bool(goal_reached(obs["achieved_goal"], obs["desired_goal"])),
            "object_pos": obs["achieved_goal"][:3].copy(),
            "gripper_pos": obs["observation"][ROBOT_OBS["tcp_pos"]].copy(),
            "target_pos": obs["desired_goal"][:3].copy(),
            "object_lost": bool(lost),
        }
