"""The simulator wrapper: the only module of the book that imports pybullet.

Every environment owns one :class:`BulletSim`, i.e. one physics client in ``p.DIRECT`` mode, so several
environments live side by side in one process without sharing bodies. Units are SI throughout (metres, seconds,
radians, newtons); positions are in the world frame whose origin lies on the table top (z = 0 is the table's
surface).
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pybullet as p
import pybullet_data
from pybullet_utils import bullet_client

#: Folder of the models shipped inside the pybullet wheel (Kuka, table, cubes, ``random_urdfs``).
DATA_PATH: str = pybullet_data.getDataPath()

#: Version of the simulated physics: bumped whenever a change makes the same seed and actions give other states,
#: so that cached evaluations of an older version are redone (2: contact pairs sorted).
SIM_VERSION: int = 2
#: Physics step (s). The Kuka models were tuned for the default 240 Hz.
PHYSICS_DT: float = 1.0 / 240.0
#: Constraint-solver iterations per physics step. Bullet's default is 50; 20 gives the same demonstrator success
#: rates (benchmarks/demonstrators.py) at about 1.3 times the speed.
SOLVER_ITERATIONS: int = 20
#: Iterations of pybullet's inverse kinematics per control step. The arm is steered from its measured pose every
#: step, so a rough solution is corrected at the next step; 8 costs about half of 20.
IK_ITERATIONS: int = 8


@dataclass(frozen=True)
class CameraSpec:
    """A fixed pinhole camera looking at ``target`` (world, m) from ``distance`` m away.

    ``yaw`` and ``pitch`` are in degrees, as in pybullet's ``computeViewMatrixFromYawPitchRoll``.
    """

    target: tuple[float, float, float] = (0.5, 0.0, 0.15)
    distance: float = 1.0
    yaw: float = 45.0
    pitch: float = -30.0
    fov: float = 50.0
    near: float = 0.05
    far: float = 3.0


@contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Send what C code prints to standard output inside the block to standard error instead: pybullet prints
    ``argv[0]=`` when it connects, which would otherwise come before a command's JSON on stdout (so ``| jq``
    failed). File descriptors are swapped, so output written by C ``printf`` is caught too; its buffer is flushed
    before they are swapped back. Where stdout has no descriptor (a notebook's captured stream) nothing is done."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        os.dup2(sys.stderr.fileno(), fd)
        yield
    finally:
        _libc_fflush()
        os.dup2(saved, fd)
        os.close(saved)


def _libc_fflush() -> None:
    """``fflush(NULL)``: write out C stdio's buffers (where libc is found)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


class BulletSim:
    """One headless PyBullet world with gravity and a 240 Hz physics step."""

    def __init__(self) -> None:
        with stdout_to_stderr():  # pybullet's "argv[0]=" line, not the caller's stdout
            self.client = bullet_client.BulletClient(connection_mode=p.DIRECT)
        self.id: int = self.client._client  # hot paths below call pybullet directly with this id
        self.client.setAdditionalSearchPath(DATA_PATH)
        self.client.setGravity(0.0, 0.0, -9.81)
        self.client.setTimeStep(PHYSICS_DT)
        # Sorted contact pairs: without this the solver visits pairs in the order they were created, which depends
        # on earlier episodes (restoreState does not reset it), so a seed and its actions could replay differently.
        self.client.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS, deterministicOverlappingPairs=1)
        self._views: dict[tuple[CameraSpec, int, int], tuple[list[float], list[float]]] = {}

    # ----------------------------------------------------------------------------------------- bodies
    def load_urdf(
        self,
        path: str,
        position: np.ndarray | tuple[float, ...] = (0.0, 0.0, 0.0),
        orientation: np.ndarray | tuple[float, ...] = (0.0, 0.0, 0.0, 1.0),
        scale: float = 1.0,
        fixed: bool = False,
    ) -> int:
        """Load a URDF (absolute path or relative to ``DATA_PATH``); returns the body id."""
        return self.client.loadURDF(
            path, list(position), list(orientation), useFixedBase=fixed, globalScaling=float(scale)
        )

    def create_box(self, half_extents: np.ndarray, mass: float, position: np.ndarray,
                   orientation: np.ndarray) -> int:
        """A rigid box (collision + visual) of ``half_extents`` (3,) m and ``mass`` kg; returns the body id."""
        half = [float(h) for h in half_extents]
        col = self.client.createCollisionShape(p.GEOM_BOX, halfExtents=half)
        vis = self.client.createVisualShape(p.GEOM_BOX, halfExtents=half)
        return self.client.createMultiBody(baseMass=float(mass), baseCollisionShapeIndex=col,
                                           baseVisualShapeIndex=vis, basePosition=list(position),
                                           baseOrientation=list(orientation))

    def create_capsule(self, radius: float, length: float, *, mass: float, position: np.ndarray,
                       orientation: np.ndarray) -> int:
        """A rigid capsule along its local z axis: a cylinder ``length`` m long (without the caps) of ``radius`` m
        with hemispherical caps; returns the body id."""
        col = self.client.createCollisionShape(p.GEOM_CAPSULE, radius=float(radius), height=float(length))
        vis = self.client.createVisualShape(p.GEOM_CAPSULE, radius=float(radius), length=float(length))
        return self.client.createMultiBody(baseMass=float(mass), baseCollisionShapeIndex=col,
                                           baseVisualShapeIndex=vis, basePosition=list(position),
                                           baseOrientation=list(orientation))

    def load_sdf(self, path: str) -> int:
        """Load the first body of an SDF file relative to ``DATA_PATH``; returns the body id."""
        return self.client.loadSDF(os.path.join(DATA_PATH, path))[0]

    def add_marker(self, radius: float, rgba: tuple[float, float, float, float]) -> int:
        """A visual-only sphere (no mass, no collision), used to show goals in images."""
        shape = self.client.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=list(rgba))
        return self.client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=shape)

    def remove(self, body: int) -> None:
        self.client.removeBody(body)

    def set_color(self, body: int, rgba: tuple[float, float, float, float], link: int = -1) -> None:
        self.client.changeVisualShape(body, link, rgbaColor=list(rgba))

    def set_friction(self, body: int, link: int, lateral: float) -> None:
        self.client.changeDynamics(body, link, lateralFriction=lateral)

    # ------------------------------------------------------------------------------------- base poses
    def pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) of the centre of mass and orientation quaternion (4,) x-y-z-w."""
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self.id)
        return np.asarray(pos, dtype=np.float64), np.asarray(orn, dtype=np.float64)

    def velocity(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """Linear (m/s) and angular (rad/s) velocity of the base, world frame."""
        lin, ang = p.getBaseVelocity(body, physicsClientId=self.id)
        return np.asarray(lin, dtype=np.float64), np.asarray(ang, dtype=np.float64)

    def set_pose(self, body: int, position: np.ndarray, orientation: np.ndarray) -> None:
        """Teleport a body and zero its velocity."""
        self.client.resetBasePositionAndOrientation(body, list(position), list(orientation))
        self.client.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def aabb(self, body: int, link: int = -1) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.client.getAABB(body, link)
        return np.asarray(lo), np.asarray(hi)

    def collision_mesh_file(self, body: int) -> tuple[str, np.ndarray]:
        """File name and mesh scale (3,) of the first collision shape of a body's base."""
        data = self.client.getCollisionShapeData(body, -1)[0]
        return data[4].decode() if isinstance(data[4], bytes) else str(data[4]), np.asarray(data[3])

    # ------------------------------------------------------------------------------------ multi-bodies
    def num_joints(self, body: int) -> int:
        return self.client.getNumJoints(body)

    def joint_positions(self, body: int, joints: list[int]) -> np.ndarray:
        return np.asarray([s[0] for s in p.getJointStates(body, joints, physicsClientId=self.id)], dtype=np.float64)

    def reset_joints(self, body: int, joints: list[int], values: np.ndarray) -> None:
        for j, q in zip(joints, values):
            self.client.resetJointState(body, j, float(q), 0.0)

    def link_frame(self, body: int, link: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World position (3,), orientation matrix (3, 3) and linear velocity (3,) of a link frame."""
        s = p.getLinkState(body, link, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=self.id)
        rot = np.asarray(p.getMatrixFromQuaternion(s[5]), dtype=np.float64).reshape(3, 3)
        return np.asarray(s[4], dtype=np.float64), rot, np.asarray(s[6], dtype=np.float64)

    def position_control(
        self,
        body: int,
        joints: list[int],
        targets: np.ndarray | list[float],
        forces: list[float],
        max_velocity: float | None = None,
        position_gain: float | None = None,
    ) -> None:
        """Send position targets (rad) to joints, each with a force limit (N or N m)."""
        extra: dict[str, float] = {}
        if max_velocity is not None:
            extra["maxVelocity"] = max_velocity
        if position_gain is not None:
            extra["positionGain"] = position_gain
            extra["velocityGain"] = 1.0
        for j, q, f in zip(joints, targets, forces):
            p.setJointMotorControl2(
                body, j, p.POSITION_CONTROL, targetPosition=float(q), force=f, physicsClientId=self.id, **extra
            )

    def inverse_kinematics(
        self,
        body: int,
        link: int,
        position: np.ndarray,
        orientation: np.ndarray,
        *,
        lower: list[float],
        upper: list[float],
        ranges: list[float],
        rest: list[float],
    ) -> np.ndarray:
        """Joint angles (all movable joints) that put ``link`` at ``position`` with ``orientation``."""
        q = p.calculateInverseKinematics(
            body,
            link,
            list(position),
            list(orientation),
            lowerLimits=lower,
            upperLimits=upper,
            jointRanges=ranges,
            restPoses=rest,
            maxNumIterations=IK_ITERATIONS,
            residualThreshold=1e-4,
            physicsClientId=self.id,
        )
        return np.asarray(q, dtype=np.float64)

    # ---------------------------------------------------------------------------------------- stepping
    def step(self, substeps: int) -> None:
        """Advance the physics by ``substeps`` steps of ``PHYSICS_DT``."""
        for _ in range(substeps):
            p.stepSimulation(physicsClientId=self.id)

    def save_state(self) -> int:
        return self.client.saveState()

    def restore_state(self, state_id: int) -> None:
        """Restore positions, velocities and contact caches (keeps episodes bit-for-bit reproducible)."""
        self.client.restoreState(stateId=state_id)

    # ---------------------------------------------------------------------------------------- rendering
    def render(self, camera: CameraSpec, width: int, height: int, shadows: bool = False) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 from TinyRenderer (pure CPU, the same on every machine)."""
        key = (camera, width, height)
        if key not in self._views:
            view = self.client.computeViewMatrixFromYawPitchRoll(
                cameraTargetPosition=list(camera.target),
                distance=camera.distance,
                yaw=camera.yaw,
                pitch=camera.pitch,
                roll=0.0,
                upAxisIndex=2,
            )
            proj = self.client.computeProjectionMatrixFOV(camera.fov, width / height, camera.near, camera.far)
            self._views[key] = (view, proj)
        view, proj = self._views[key]
        _, _, rgba, _, _ = self.client.getCameraImage(
            width,
            height,
            viewMatrix=view,
            projectionMatrix=proj,
            shadow=int(shadows),
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def close(self) -> None:
        try:
            self.client.disconnect()
        except p.error:  # already disconnected
            pass


def quat_from_yaw(yaw: float) -> np.ndarray:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` rad about the world z axis."""
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])


def yaw_from_quat(q: np.ndarray) -> float:
    """Yaw (rad, in (-pi, pi]) of a quaternion (x, y, z, w), the rotation about world z."""
    x, y, z, w = q
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion (x, y, z, w) from roll, pitch, yaw (rad), the same convention as pybullet."""
    return np.asarray(p.getQuaternionFromEuler([roll, pitch, yaw]))
