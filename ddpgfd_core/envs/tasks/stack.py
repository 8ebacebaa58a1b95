"""Stacking (the paper's Fig. 1b): put block A on top of block B, leaving B where it was."""

from __future__ import annotations

import numpy as np

from ddpgfd_core.envs.sim import BulletSim, quat_from_yaw
from ddpgfd_core.envs.tasks.base import GraspPoint, Task, cube_grasp, cube_grasp_yaw
from ddpgfd_core.envs.tasks.pick_and_place import CUBE_HALF, CUBE_URDF

BLOCK_A_RGBA = (0.85, 0.25, 0.2, 1.0)  # red: the block to move
BLOCK_B_RGBA = (0.2, 0.35, 0.85, 1.0)  # blue: the base


class StackTask(Task):
    """Two 5 cm blocks at random positions and yaws; A must end resting on B.

    The goal is 6-D: ``desired_goal = [b0 + (0, 0, 5 cm), b0]`` where ``b0`` is B's starting centre, and
    ``achieved_goal = [a, b]``, the centres of A and B now. Success (Eq. 8 applied to both parts): A within 3 cm of
    the spot on top of B's start, *and* B within 3 cm of its start, so knocking B away does not count. Success does
    not require the gripper to let go, but the scripted demonstrator releases A and backs off, so a demo ends with A
    standing on B by itself.
    """

    name = "stack"
    horizon = 70
    goal_dim = 6

    def __init__(self, object_yaw_range: float = 0.25 * np.pi) -> None:
        super().__init__()
        if not 0.0 <= object_yaw_range <= np.pi:
            raise ValueError(f"object_yaw_range must lie in [0, pi] rad, got {object_yaw_range!r}.")
        self.object_yaw_range = object_yaw_range

    def load(self, sim: BulletSim) -> None:
        a = sim.load_urdf(CUBE_URDF, (0.6, 0.1, CUBE_HALF))
        b = sim.load_urdf(CUBE_URDF, (0.6, -0.1, CUBE_HALF))
        sim.set_color(a, BLOCK_A_RGBA)
        sim.set_color(b, BLOCK_B_RGBA)
        self.objects = [a, b]

    def reset(self, sim: BulletSim, rng: np.random.Generator) -> None:
        b_xy = self.sample_xy(rng)
        a_xy = self.sample_xy(rng, avoid=[b_xy])
        for body, xy in ((self.objects[0], a_xy), (self.objects[1], b_xy)):
            yaw = rng.uniform(-self.object_yaw_range, self.object_yaw_range)
            sim.set_pose(body, np.array([xy[0], xy[1], CUBE_HALF]), quat_from_yaw(yaw))
        b0 = np.array([b_xy[0], b_xy[1], CUBE_HALF])
        self.rest_height = CUBE_HALF
        self.goal = np.concatenate([b0 + np.array([0.0, 0.0, 2 * CUBE_HALF]), b0])

    def achieved_goal(self, sim: BulletSim) -> np.ndarray:
        return np.concatenate([sim.pose(self.objects[0])[0], sim.pose(self.objects[1])[0]])

    def grasp_point(self, sim: BulletSim, yaw: float | None = None) -> GraspPoint:
        pos, orn = sim.pose(self.objects[0])
        return cube_grasp(pos, orn, 2 * CUBE_HALF, yaw)

    def base_yaw(self, sim: BulletSim) -> float:
        """The yaw (rad, in [-pi/4, pi/4)) that lines A's faces up with B's when placing."""
        return cube_grasp_yaw(sim.pose(self.objects[1])[1])
