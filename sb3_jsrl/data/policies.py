"""The policy a collection run rolls out, named as a guide spec (``random``, ``expert``, ``sac:model.zip``, ...)."""

import os
import warnings

from stable_baselines3.common.vec_env import VecEnv

from sb3_jsrl.common.guide_specs import load_guide
from sb3_jsrl.common.guides import GuideLike


def resolve_policy(spec: str, venv: VecEnv, seed: int | None = None, trusted: bool = False) -> GuideLike:
    """
    :param spec: a guide spec (:func:`~sb3_jsrl.common.guide_specs.load_guide`): ``random``, ``expert`` (the env's
        own ``expert_action()``), ``bc:guide.pt``, ``sac:model.zip``, ...; a bare path to a BC guide file is read as
        ``bc:path`` (deprecated)
    :param venv: the VecEnv the policy will act in
    :param seed: seed of ``random`` when the spec gives none
    :param trusted: let a model file run code when loaded (see docs/security.md)
    :return: the guide
    """
    if os.path.isfile(spec) and ":" not in spec:
        warnings.warn(f"A bare path as policy is deprecated: write 'bc:{spec}'", DeprecationWarning, stacklevel=2)
        spec = f"bc:{spec}"
    if spec == "random":
        spec = f"random?seed={seed!r}"
    return load_guide(spec, venv=venv, trusted=trusted)
