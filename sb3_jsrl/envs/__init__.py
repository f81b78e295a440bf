"""Environments that ship with sb3-jsrl, registered with gymnasium under the ``sb3_jsrl/`` namespace."""

import gymnasium

from sb3_jsrl.envs.combination_lock import CombinationLock, CombinationLockGuide


def register_envs() -> None:
    """Register the package's environments with gymnasium (called on ``import sb3_jsrl``)."""
    gymnasium.register(
        id="sb3_jsrl/CombinationLock-v0",
        entry_point="sb3_jsrl.envs.combination_lock:CombinationLock",
    )
    # String entry points: pybullet (the ``kuka`` extra) is imported only when a Kuka env is made.
    gymnasium.register(id="sb3_jsrl/KukaGrasp-v0", entry_point="sb3_jsrl.envs.kuka:KukaGraspEnv")
    gymnasium.register(id="sb3_jsrl/KukaInstanceGrasp-v0", entry_point="sb3_jsrl.envs.kuka:KukaInstanceGraspEnv")
    # gymnasium-robotics' PointMaze with a sparse reward and episodes that end at the goal (the ``data`` extra).
    gymnasium.register(id="sb3_jsrl/PointMaze-v0", entry_point="sb3_jsrl.envs.pointmaze:make_pointmaze_env")
    # v1: the same task and physics as v0, drawn cheaper (docs/kuka.md).
    gymnasium.register(id="sb3_jsrl/KukaGrasp-v1", entry_point="sb3_jsrl.envs.kuka:KukaGraspEnv", kwargs={"version": 1})
    gymnasium.register(
        id="sb3_jsrl/KukaInstanceGrasp-v1", entry_point="sb3_jsrl.envs.kuka:KukaInstanceGraspEnv", kwargs={"version": 1}
    )
    # v2: v1 without pybullet_data's object whose mesh has only NaN vertices (docs/kuka.md).
    gymnasium.register(id="sb3_jsrl/KukaGrasp-v2", entry_point="sb3_jsrl.envs.kuka:KukaGraspEnv", kwargs={"version": 2})
    gymnasium.register(
        id="sb3_jsrl/KukaInstanceGrasp-v2", entry_point="sb3_jsrl.envs.kuka:KukaInstanceGraspEnv", kwargs={"version": 2}
    )


__all__ = ["CombinationLock", "CombinationLockGuide", "register_envs"]
