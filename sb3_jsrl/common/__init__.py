from sb3_jsrl.common.callbacks import JSRLCallback
from sb3_jsrl.common.evaluation import evaluate_combined_policy, evaluate_guide
from sb3_jsrl.common.guides import EnvMethodGuide, GuideAdapter, PredictingGuide
from sb3_jsrl.common.jsrl_vec_env import JSRLVecEnvWrapper, find_jsrl_wrapper
from sb3_jsrl.common.schedules import Curriculum, stage_horizons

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
