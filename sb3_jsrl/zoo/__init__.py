"""RL Baselines3 Zoo integration: the ``jsrl-zoo`` command, the JSRL algorithm names and a YAML-friendly callback."""

from sb3_jsrl.zoo.algorithms import JSRL_ALGOS, default_config, hyperparams_dir, register_zoo_algorithms
from sb3_jsrl.zoo.callbacks import ZooJSRLCallback, mirror_vec_env

__all__ = ["JSRL_ALGOS", "ZooJSRLCallback", "default_config", "hyperparams_dir", "mirror_vec_env", "register_zoo_algorithms"]
