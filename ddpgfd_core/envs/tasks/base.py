"""What every task shares: the workspace, the sparse reward of Eq. 8, and the interface the env calls.

A task owns its objects and its goal. The env calls, in order, ``remove_episode_bodies`` (before the world is
restored to its saved start), ``reset`` (place objects, draw a goal), then every step ``achieved_goal``,
``object_states`` and ``is_lost``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ddpgfd_core.envs.sim import BulletSim, yaw_from_quat

#: Eq. 8: success when the object is within this distance (m) of its goal.
DISTANCE_THRESHOLD: float = 0.03

#: Where objects and goals are drawn (m, world frame; the table top is z = 0).
OBJECT_X: tuple[float, float] = (0.45, 0.70)
OBJECT_Y: tuple[float, float] = (-0.15, 0.15)
#: Heights above the resting height for goals in the air (m).
AIR_GOAL_HEIGHT: tuple[float, float] = (0.05, 0.20)
#: Smallest horizontal distance (m) between an object's start and its goal, and between two objects.
MIN_SEPARATION: float = 0.10
#: An object below this height (m) or this far from the table's centre (m, per axis) has left the table.
LOST_BELOW_Z: float = -0.05
TABLE_CENTRE: tuple[float, float] = (0.5, 0.0)
TABLE_HALF_EXTENT: tuple[float, float] = (0.74, 0.49)


def goal_reached(achieved_goal: np.ndarray, desired_goal: np.ndarray, threshold: float = DISTANCE_THRESHOLD) -> np.ndarray:
    """Eq. 8 over a leading batch axis: 1.0 where every 3-D part of the goal lies within ``threshold`` m.

    ``achieved_goal`` and ``desired_goal`` have shape (..., 3k): k objects, each with its own goal position (k = 1
    for pick-and-place, 2 for stacking). Returns float32 of shape (...,).
    """
    ag = np.asarray(achieved_goal, dtype=np.float64)
    dg = np.asarray(desired_goal, dtype=np.float64)
    if ag.shape != dg.shape or ag.shape[-1] % 3 != 0:
        raise ValueError(
            f"achieved_goal {ag.shape} and desired_goal {dg.shape} must have the same shape, ending in a multiple of 3."
        )
    parts = (ag - dg).reshape(*ag.shape[:-1], -1, 3)
    return np.all(np.linalg.norm(parts, axis=-1) < threshold, axis=-1).astype(np.float32)


@dataclass(frozen=True)
class GraspPoint:
    """Where a scripted demonstrator should put the TCP to grasp an object (world frame).

    ``position`` (m) is the point between the finger pads, ``yaw`` (rad) the direction in which the fingers close
    and ``width`` (m) the object's extent along that direction.
    """

    position: np.ndarray
    yaw: float
    width: float


class Task(ABC):
    """A manipulation task: its objects, its goal and its episode length."""

    #: Short name used on the command line and in file names.
    name: str = ""
    #: Episode length in control steps; episodes end by truncation only.
    horizon: int = 50
    #: Length of ``achieved_goal`` / ``desired_goal``.
    goal_dim: int = 3
    #: Length of ``shape_features``: 0 where the objects never change (cubes), 6 for irregular objects.
    shape_dim: int = 0

    def __init__(self) -> None:
        self.goal: np.ndarray = np.zeros(self.goal_dim)
        self.objects: list[int] = []
        #: Height (m) of the target object's centre resting on the table at the start of the episode.
        self.rest_height: float = 0.0
        #: Whether this episode's goal lies on the table (else in the air, where the object must be held).
        self.goal_on_table: bool = True

    # ----------------------------------------------------------------------------------- lifecycle
    @abstractmethod
    def load(self, sim: BulletSim) -> None:
        """Load the bodies that live for the whole life of the env (before the start state is saved)."""

    def remove_episode_bodies(self, sim: BulletSim) -> None:
        """Remove bodies loaded for the last episode only (none by default)."""

    @abstractmethod
    def reset(self, sim: BulletSim, rng: np.random.Generator) -> None:
        """Place the objects and draw a goal, using only ``rng`` for randomness."""

    # ----------------------------------------------------------------------------------------- state
    @property
    def n_objects(self) -> int:
        return len(self.objects)

    @property
    def target_object(self) -> int:
        """The body the agent must move (the detection loss's "object")."""
        return self.objects[0]

    def target_position(self) -> np.ndarray:
        """Goal position (3,) of the target object (the detection loss's "target")."""
        return self.goal[:3].copy()

    @abstractmethod
    def achieved_goal(self, sim: BulletSim) -> np.ndarray:
        """Object position(s) compared with ``self.goal``, shape (goal_dim,)."""

    def object_states(self, sim: BulletSim) -> np.ndarray:
        """Per object: position (3), quaternion x-y-z-w (4), linear (3) and angular (3) velocity: (13 * n,)."""
        parts = []
        for body in self.objects:
            pos, orn = sim.pose(body)
            lin, ang = sim.velocity(body)
            parts.append(np.concatenate([pos, orn, lin, ang]))
        return np.concatenate(parts)

    def shape_features(self, sim: BulletSim) -> np.ndarray:
        """What the full state must say about the objects' geometry when it varies between episodes:
        ``(shape_dim,)``, empty by default (a cube's size is a constant the critics need not be told)."""
        return np.zeros(0)

    def is_lost(self, sim: BulletSim) -> bool:
        """True when an object has fallen or been pushed off the table."""
        for body in self.objects:
            pos, _ = sim.pose(body)
            off_x = abs(pos[0] - TABLE_CENTRE[0]) > TABLE_HALF_EXTENT[0]
            off_y = abs(pos[1] - TABLE_CENTRE[1]) > TABLE_HALF_EXTENT[1]
            if pos[2] < LOST_BELOW_Z or off_x or off_y or not np.all(np.isfinite(pos)):
                return True
        return False

    @abstractmethod
    def grasp_point(self, sim: BulletSim, yaw: float | None = None) -> GraspPoint:
        """Where to grasp the target object now, closing the fingers along ``yaw`` (rad) or, when ``yaw`` is None,
        along the best direction (used by the scripted demonstrators, not by the agent)."""

    # -------------------------------------------------------------------------------------- helpers
    @staticmethod
    def sample_xy(rng: np.random.Generator, avoid: list[np.ndarray] | None = None) -> np.ndarray:
        """A point (2,) in the object region at least ``MIN_SEPARATION`` from every point in ``avoid``."""
        avoid = avoid or []
        for _ in range(1000):
            xy = np.array([rng.uniform(*OBJECT_X), rng.uniform(*OBJECT_Y)])
            if all(np.linalg.norm(xy - a[:2]) >= MIN_SEPARATION for a in avoid):
                return xy
        raise RuntimeError("could not place an object away from the others; the object region is too small.")


def cube_grasp_yaw(orientation: np.ndarray) -> float:
    """The gripper yaw (rad, in [-pi/4, pi/4)) that closes the fingers across a cube's faces."""
    yaw = yaw_from_quat(orientation)
    return float((yaw + 0.25 * np.pi) % (0.5 * np.pi) - 0.25 * np.pi)


def cube_grasp(position: np.ndarray, orientation: np.ndarray, side: float, yaw: float | None) -> GraspPoint:
    """Grasp of a cube of edge ``side`` (m) at its centre, across its faces or along a given ``yaw``."""
    best = cube_grasp_yaw(orientation)
    if yaw is None:
        return GraspPoint(position=position, yaw=best, width=side)
    off = abs((yaw - best + 0.25 * np.pi) % (0.5 * np.pi) - 0.25 * np.pi)  # misalignment, in [0, pi/4]
    return GraspPoint(position=position, yaw=float(yaw), width=float(side * (np.cos(off) + np.sin(off))))
