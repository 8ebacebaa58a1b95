"""Pick-and-place (the paper's Fig. 1a): move a 5 cm cube to a goal on the table or in the air."""

from __future__ import annotations

import numpy as np

from ddpgfd_core.envs.sim import BulletSim, quat_from_yaw
from ddpgfd_core.envs.tasks.base import AIR_GOAL_HEIGHT, GraspPoint, Task, cube_grasp

CUBE_URDF = "cube_small.urdf"  # 5 cm, 0.1 kg
CUBE_HALF = 0.025  # m
CUBE_RGBA = (0.85, 0.25, 0.2, 1.0)


class PickAndPlaceTask(Task):
    """A cube starts at a random position and yaw; the goal is a point on the table or above it.

    ``achieved_goal`` is the cube's centre (3,), ``desired_goal`` the goal point (3,). Success (Eq. 8): the centre
    within 3 cm of the goal. A goal in the air must be held there, so the reward is earned while carrying.

    Args:
        air_goal_prob: probability that the goal lies 5-20 cm above the table instead of on it.
        object_yaw_range: the cube's yaw is drawn from [-range, range] rad (pi/4 covers every orientation of a
            cube; 0 gives axis-aligned cubes, the easy case for 4-D actions).
    """

    name = "pick_and_place"
    horizon = 50
    goal_dim = 3

    def __init__(self, air_goal_prob: float = 0.5, object_yaw_range: float = 0.25 * np.pi) -> None:
        super().__init__()
        if not 0.0 <= air_goal_prob <= 1.0:
            raise ValueError(f"air_goal_prob must lie in [0, 1], got {air_goal_prob!r}.")
        if not 0.0 <= object_yaw_range <= np.pi:
            raise ValueError(f"object_yaw_range must lie in [0, pi] rad, got {object_yaw_range!r}.")
        self.air_goal_prob = air_goal_prob
        self.object_yaw_range = object_yaw_range

    def load(self, sim: BulletSim) -> None:
        cube = sim.load_urdf(CUBE_URDF, (0.6, 0.0, CUBE_HALF))
        sim.set_color(cube, CUBE_RGBA)
        self.objects = [cube]

    def reset(self, sim: BulletSim, rng: np.random.Generator) -> None:
        xy = self.sample_xy(rng)
        yaw = rng.uniform(-self.object_yaw_range, self.object_yaw_range)
        sim.set_pose(self.objects[0], np.array([xy[0], xy[1], CUBE_HALF]), quat_from_yaw(yaw))
        goal_xy = self.sample_xy(rng, avoid=[xy])
        self.goal_on_table = bool(rng.uniform() >= self.air_goal_prob)
        height = 0.0 if self.goal_on_table else rng.uniform(*AIR_GOAL_HEIGHT)
        self.rest_height = CUBE_HALF
        self.goal = np.array([goal_xy[0], goal_xy[1], CUBE_HALF + height])

    def achieved_goal(self, sim: BulletSim) -> np.ndarray:
        return sim.pose(self.objects[0])[0]

    def grasp_point(self, sim: BulletSim, yaw: float | None = None) -> GraspPoint:
        pos, orn = sim.pose(self.objects[0])
        return cube_grasp(pos, orn, 2 * CUBE_HALF, yaw)
