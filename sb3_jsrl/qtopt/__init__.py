"""QT-Opt as an SB3 algorithm: Q-learning over continuous actions with the cross-entropy method, the JSRL paper's
learner for vision-based grasping."""

from sb3_jsrl.qtopt.policies import CnnPolicy, MlpPolicy, MultiInputPolicy, QNetwork, QTOptPolicy, cem_maximise
from sb3_jsrl.qtopt.qtopt import LOSSES, QTOpt

__all__ = ["LOSSES", "CnnPolicy", "MlpPolicy", "MultiInputPolicy", "QNetwork", "QTOpt", "QTOptPolicy", "cem_maximise"]
