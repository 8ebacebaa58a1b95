"""Environments of the book.

``register_envs()`` registers every id with Gymnasium (``import ddpgfd_core`` has it done as soon as Gymnasium is
imported). The entry points are strings, so nothing heavy (pybullet) is imported until an environment is made, and
this module itself imports nothing: the command line reads its names without loading Gymnasium.

=====================================  ==============================================================
id                                     what it is
=====================================  ==============================================================
``ddpgfd/KukaPickAndPlace-v0``         Kuka + WSG50 moves a 5 cm cube to a goal on the table or in the air
``ddpgfd/KukaStack-v0``                Kuka places block A on top of block B (B stays where it is)
``ddpgfd/KukaIrregularPickAndPlace-v0``  pick-and-place of pybullet_data's ``random_urdfs`` objects
``ddpgfd/KukaElongatedPickAndPlace-v0``  bars and capsules wider than the open fingers, at a random yaw
``ddpgfd/PointReach-v0``               a point mass reaching a goal in the plane, pure NumPy (tests, chapter 02)
=====================================  ==============================================================
"""

from __future__ import annotations
KUKA_ENV_IDS: dict[str, str] = {
    "pick_and_place": "ddpgfd/KukaPickAndPlace-v0",
    "stack": "ddpgfd/KukaStack-v0",
    "irregular": "ddpgfd/KukaIrregularPickAndPlace-v0",
    "elongated": "ddpgfd/KukaElongatedPickAndPlace-v0",
}
TOY_ENV_IDS: dict[str, str] = {"point_reach": "ddpgfd/PointReach-v0"}
OBS_MODES: tuple[str, ...] = ("state", "pixels")
"""What an env returns (``obs_mode``) and an actor sees (``EnvConfig.obs``): low-dimensional state, or an image too."""
ACTION_DIMS: tuple[int, ...] = (4, 5)
"""Action dimensions of the Kuka envs: (x, y, z, gripper) or (x, y, z, rz, gripper)."""


def register_envs() -> None:
    """Register every environment id of the book with Gymnasium (idempotent)."""
    import gymnasium as gym

    for task, env_id in KUKA_ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="ddpgfd_core.envs.kuka_env:KukaGoalEnv", kwargs={"task": task})
    if TOY_ENV_IDS["point_reach"] not in gym.registry:
        gym.register(id=TOY_ENV_IDS["point_reach"], entry_point="ddpgfd_core.envs.toy:PointReachEnv")


__all__ = ["ACTION_DIMS", "KUKA_ENV_IDS", "OBS_MODES", "TOY_ENV_IDS", "register_envs"]
