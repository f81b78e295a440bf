import os

from sb3_jsrl.common import (
    Curriculum,
    EnvMethodGuide,
    JSRLCallback,
    JSRLVecEnvWrapper,
    evaluate_combined_policy,
    evaluate_guide,
    find_jsrl_wrapper,
    stage_horizons,
)
from sb3_jsrl.envs import CombinationLock, CombinationLockGuide, register_envs

with open(os.path.join(os.path.dirname(__file__), "version.txt")) as file_handler:
    __version__ = file_handler.read().strip()

register_envs()

__all__ = [
    "CombinationLock",
    "CombinationLockGuide",
    "Curriculum",
    "EnvMethodGuide",
    "JSRLCallback",
    "JSRLVecEnvWrapper",
    "__version__",
    "evaluate_combined_policy",
    "evaluate_guide",
    "find_jsrl_wrapper",
    "stage_horizons",
]
