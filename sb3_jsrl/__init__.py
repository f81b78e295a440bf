"""Jump-Start RL for Stable-Baselines3. ``import sb3_jsrl`` registers the package's env ids and guide specs; the
names below are imported when first used (PEP 562), so that importing the package, and ``sb3-jsrl --help``, do not
import torch and SB3."""

from typing import TYPE_CHECKING

from sb3_jsrl.common.lazy import lazy_attributes
from sb3_jsrl.common.version import __version__
from sb3_jsrl.envs import CombinationLock, CombinationLockGuide
from sb3_jsrl.registration import register_all

if TYPE_CHECKING:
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
    from sb3_jsrl.common.guide_specs import load_guide, register_guide, register_guide_kind

register_all()

_CORE = [
    "Curriculum",
    "EnvMethodGuide",
    "JSRLCallback",
    "JSRLVecEnvWrapper",
    "evaluate_combined_policy",
    "evaluate_guide",
    "find_jsrl_wrapper",
    "stage_horizons",
]
__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        **dict.fromkeys(_CORE, "sb3_jsrl.common"),
        **dict.fromkeys(["load_guide", "register_guide", "register_guide_kind"], "sb3_jsrl.common.guide_specs"),
    },
)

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
    "load_guide",
    "register_guide",
    "register_guide_kind",
    "stage_horizons",
]
