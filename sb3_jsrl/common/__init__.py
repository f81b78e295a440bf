"""The core: the callback, the wrapper, the schedules, evaluation and guides. Its names are imported when first used
(PEP 562), so that ``sb3-jsrl --help`` and registering the package's guides do not import torch and SB3."""

from typing import TYPE_CHECKING

from sb3_jsrl.common.lazy import lazy_attributes

if TYPE_CHECKING:
    from sb3_jsrl.common.callbacks import JSRLCallback
    from sb3_jsrl.common.evaluation import evaluate_combined_policy, evaluate_guide
    from sb3_jsrl.common.guides import EnvMethodGuide, GuideAdapter, PredictingGuide
    from sb3_jsrl.common.jsrl_vec_env import JSRLVecEnvWrapper, find_jsrl_wrapper
    from sb3_jsrl.common.schedules import Curriculum, stage_horizons

__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        "JSRLCallback": "sb3_jsrl.common.callbacks",
        "Curriculum": "sb3_jsrl.common.schedules",
        "stage_horizons": "sb3_jsrl.common.schedules",
        "evaluate_combined_policy": "sb3_jsrl.common.evaluation",
        "evaluate_guide": "sb3_jsrl.common.evaluation",
        "EnvMethodGuide": "sb3_jsrl.common.guides",
        "GuideAdapter": "sb3_jsrl.common.guides",
        "PredictingGuide": "sb3_jsrl.common.guides",
        "JSRLVecEnvWrapper": "sb3_jsrl.common.jsrl_vec_env",
        "find_jsrl_wrapper": "sb3_jsrl.common.jsrl_vec_env",
    },
)

__all__ = [
    "Curriculum",
    "EnvMethodGuide",
    "GuideAdapter",
    "JSRLCallback",
    "JSRLVecEnvWrapper",
    "PredictingGuide",
    "evaluate_combined_policy",
    "evaluate_guide",
    "find_jsrl_wrapper",
    "stage_horizons",
]
