"""Pick-and-place of irregularly shaped objects (the paper's Table 2), from pybullet_data's ``random_urdfs``.

``random_urdfs`` holds 1000 procedurally generated objects, folders ``000`` to ``999``, each 0.1 kg. As in
pybullet's stock Kuka env, folders whose number ends in 0 form the *test* split (100 objects) and the others the
*train* split (900). Object 168 has NaN vertices in its mesh and is left out, and so are sheets too thin to be
picked off a table (``MIN_THICKNESS``). The file list is sorted, and the object of an episode is drawn with the
episode's seeded generator.

The objects are scaled by ``object_scale`` (0.7 by default). The paper's Table 2 rests on the premise that a
gripper with a fixed yaw (4-D actions) often cannot hold an irregular object that a turning one (5-D) can. With
these objects that premise is weak: ``python benchmarks/demonstrators.py`` measures how many objects, as they lie,
are wider than the open fingers (about 10 cm) across the scripted grasp, and how often the scripted 4-D and 5-D
grasps succeed, at scale 0.7 and 1.0 (``data/results/demonstrators.json``); the 4-D grasp succeeds about as often
as the 5-D one even at full size, where about half the objects are wider than the open fingers across the
fixed-yaw grasp.
"""

from __future__ import annotations

import glob
import os
from functools import lru_cache

import numpy as np

from ddpgfd_core.envs.robot import wrap_half_turn
from ddpgfd_core.envs.sim import DATA_PATH, BulletSim, quat_from_yaw
from ddpgfd_core.envs.tasks.base import AIR_GOAL_HEIGHT, GraspPoint, Task

#: Meshes in ``random_urdfs`` are scaled by this in their URDFs.
URDF_MESH_SCALE = 0.015
#: Objects whose meshes are broken (NaN vertices).
BROKEN_OBJECTS: frozenset[str] = frozenset({"168"})
#: Objects thinner than this (m, after scaling) are sheets that fall flat and that no parallel gripper can pick
#: off a table; they are left out of both splits (14 of the train split and 2 of the test split at scale 0.7).
MIN_THICKNESS = 0.015
#: Physics steps that let a freshly placed object settle on the table.
SETTLE_STEPS = 40
SPLITS = ("train", "test")
OBJECT_RGBA = (0.9, 0.6, 0.1, 1.0)


def object_files(split: str, object_scale: float | None = None) -> list[str]:
    """Sorted URDF paths of the ``train`` (number not ending in 0) or ``test`` (ending in 0) split.

    With ``object_scale`` given, objects thinner than ``MIN_THICKNESS`` at that scale are left out.
    """
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}.")
    paths = sorted(glob.glob(os.path.join(DATA_PATH, "random_urdfs", "*", "*.urdf")))
    out = []
    for path in paths:
        number = os.path.basename(os.path.dirname(path))
        if number in BROKEN_OBJECTS or number.endswith("0") != (split == "test"):
            continue
        if object_scale is not None and np.ptp(mesh_vertices(path), axis=0).min() * object_scale < MIN_THICKNESS:
            continue
        out.append(path)
    return out


@lru_cache(maxsize=1024)
def mesh_vertices(urdf_path: str) -> np.ndarray:
    """Vertices (N, 3) of an object's mesh in its own frame, in metres at ``object_scale`` 1."""
    obj = urdf_path[: -len(".urdf")] + ".obj"
    rows = [line.split()[1:4] for line in open(obj) if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float64) * URDF_MESH_SCALE


def narrowest_yaw(points_xy: np.ndarray, n_angles: int = 90) -> tuple[float, float]:
    """The direction (rad) along which a 2-D point set is narrowest, and that width (m)."""
    angles = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n_angles, endpoint=False)
    proj = points_xy @ np.stack([np.cos(angles), np.sin(angles)])
    widths = proj.max(axis=0) - proj.min(axis=0)
    k = int(np.argmin(widths))
    return float(angles[k]), float(widths[k])


class IrregularPickAndPlaceTask(Task):
    """Like :class:`PickAndPlaceTask`, with an irregular object drawn from a split each episode.

    ``achieved_goal`` is the object's centre of mass (3,), ``desired_goal`` a point on the table or 5-20 cm above
    the object's resting height. Success: centre of mass within 3 cm of the goal.

    Args:
        split: ``"train"`` (885 objects at scale 0.7) or ``"test"`` (98).
        object_scale: uniform scale applied to every object (see the module docstring).
        air_goal_prob: probability that the goal lies in the air.
    """

    name = "irregular"
    horizon = 50
    goal_dim = 3
    shape_dim = 6

    def __init__(self, split: str = "train", object_scale: float = 0.7, air_goal_prob: float = 0.5) -> None:
        super().__init__()
        if not 0.1 <= object_scale <= 2.0:
            raise ValueError(f"object_scale must lie in [0.1, 2.0], got {object_scale!r}.")
        if not 0.0 <= air_goal_prob <= 1.0:
            raise ValueError(f"air_goal_prob must lie in [0, 1], got {air_goal_prob!r}.")
        self.split = split
        self.files = object_files(split, object_scale)
        self.object_scale = object_scale
        self.air_goal_prob = air_goal_prob
        self.object_file: str = ""

    def load(self, sim: BulletSim) -> None:
        self.objects = []  # one object per episode, loaded in reset()

    def remove_episode_bodies(self, sim: BulletSim) -> None:
        for body in self.objects:
            sim.remove(body)
        self.objects = []

    def reset(self, sim: BulletSim, rng: np.random.Generator) -> None:
        self.object_file = self.files[int(rng.integers(len(self.files)))]
        xy = self.sample_xy(rng)
        yaw = rng.uniform(-np.pi, np.pi)
        body = sim.load_urdf(self.object_file, (xy[0], xy[1], 0.3), quat_from_yaw(yaw), scale=self.object_scale)
        sim.set_color(body, OBJECT_RGBA)
        lo, _ = sim.aabb(body)
        pos, orn = sim.pose(body)
        sim.set_pose(body, pos - np.array([0.0, 0.0, lo[2] - 0.001]), orn)
        self.settle_and_draw_goal(sim, body, rng)

    def settle_and_draw_goal(self, sim: BulletSim, body: int, rng: np.random.Generator) -> None:
        """Let the episode's freshly placed object settle, then draw its goal: on the table or 5-20 cm above its
        resting height, away from where it lies."""
        self.objects = [body]
        sim.step(SETTLE_STEPS)
        rest = sim.pose(body)[0]
        goal_xy = self.sample_xy(rng, avoid=[rest])
        self.goal_on_table = bool(rng.uniform() >= self.air_goal_prob)
        height = 0.0 if self.goal_on_table else rng.uniform(*AIR_GOAL_HEIGHT)
        self.rest_height = float(rest[2])
        self.goal = np.array([goal_xy[0], goal_xy[1], rest[2] + height])

    def achieved_goal(self, sim: BulletSim) -> np.ndarray:
        return sim.pose(self.objects[0])[0]

    def shape_features(self, sim: BulletSim) -> np.ndarray:
        """The object's extent from its centre of mass along the world axes, from its mesh as it lies now:
        ``(lo - com, hi - com)`` (6,), metres (PyBullet's own AABB adds margins of 1-4 cm). Objects differ from
        episode to episode, and without this the state would not say how tall or wide this one is."""
        vertices = self.world_vertices(sim)
        com = sim.pose(self.objects[0])[0]
        return np.concatenate([vertices.min(axis=0) - com, vertices.max(axis=0) - com])

    def body_points(self) -> np.ndarray:
        """Points (N, 3) of the episode's object in its own frame, metres: its mesh vertices at ``object_scale``."""
        return mesh_vertices(self.object_file) * self.object_scale

    def world_vertices(self, sim: BulletSim) -> np.ndarray:
        """The object's points (``body_points``) in the world frame (N, 3), as it lies now."""
        pos, orn = sim.pose(self.objects[0])
        rot = np.asarray(sim.client.getMatrixFromQuaternion(list(orn))).reshape(3, 3)
        return pos + self.body_points() @ rot.T

    def grasp_point(self, sim: BulletSim, yaw: float | None = None) -> GraspPoint:
        """The middle of the object along the closing direction, at half its height (at most 2 cm below its
        top); with ``yaw=None`` the fingers close across the object's narrowest side."""
        v = self.world_vertices(sim)
        if yaw is None:
            yaw, _ = narrowest_yaw(v[:, :2])
        axis = np.array([np.cos(yaw), np.sin(yaw)])
        normal = np.array([-axis[1], axis[0]])
        along, across = v[:, :2] @ axis, v[:, :2] @ normal
        # Across the fingers: the middle of the object. Along the finger pads: under the centre of mass, so the
        # object does not pivot in the grasp (clipped to stay 1 cm inside the object's outline).
        com = sim.pose(self.objects[0])[0][:2]
        com_across = float(np.clip(com @ normal, across.min() + 0.01, across.max() - 0.01)) if np.ptp(across) > 0.02 else 0.5 * (across.max() + across.min())
        mid = 0.5 * (along.max() + along.min()) * axis + com_across * normal
        lo_z, hi_z = v[:, 2].min(), v[:, 2].max()
        z = float(np.clip(0.5 * (lo_z + hi_z), 0.0, max(hi_z - 0.02, 0.0)))
        return GraspPoint(
            position=np.array([mid[0], mid[1], z]), yaw=float(wrap_half_turn(yaw)), width=float(along.max() - along.min())
        )
