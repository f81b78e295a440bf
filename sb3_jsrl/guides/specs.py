"""The package's guide specs: factories for scripted guides by name, and loaders for guide files by kind."""

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sb3_jsrl.envs.combination_lock import CombinationLockGuide
from sb3_jsrl.guides.scripted import MountainCarEnergyGuide

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv

    from sb3_jsrl.bc.guide import BCGuide
    from sb3_jsrl.common.guides import EnvMethodGuide, GuideLike, RandomGuide

# The guides' classes are imported where a guide is made: `import sb3_jsrl` registers these without importing torch.


def expert(venv: "VecEnv | None") -> "EnvMethodGuide":
    """Each sub-env's own privileged expert, ``env.unwrapped.expert_action()`` (the Kuka envs, the toy envs)."""
    from sb3_jsrl.common.guides import EnvMethodGuide

    return EnvMethodGuide("expert_action")


def random(venv: "VecEnv | None", seed: int | None = None) -> "RandomGuide":
    """Uniformly random actions from the action space of the env the guide acts in."""
    from sb3_jsrl.common.guides import RandomGuide

    if venv is None:
        raise ValueError("The 'random' guide samples the action space of the env it acts in, but no env was given")
    return RandomGuide(venv.action_space, seed=seed)


def combination_lock(venv: "VecEnv | None", epsilon: float = 0.0, seed: int | None = None) -> "GuideLike":
    """The noisy optimal guide of the combination lock the guide acts in (it reads the lock's combination)."""
    if venv is None:
        raise ValueError(
            "The 'combination_lock' guide reads the combination of the env it acts in, but no env was given: "
            "pass venv= to load_guide, or give the spec to JSRLVecEnvWrapper / JSRLCallback, which do"
        )
    if not venv.has_attr("combination"):
        spec = venv.get_attr("spec", indices=[0])[0]
        env = f"the env {spec.id!r}" if spec is not None else "the env"
        raise ValueError(
            f"The 'combination_lock' guide reads the combination of the lock it acts in, but {env} has none: it guides "
            "only sb3_jsrl/CombinationLock-v0"
        )
    combinations = venv.get_attr("combination")
    if any(list(combination) != list(combinations[0]) for combination in combinations):
        raise ValueError(
            f"The 'combination_lock' guide needs one combination, but the {venv.num_envs} sub-envs have different ones "
            f"({[list(c) for c in combinations]}): give every sub-env the same combination_seed"
        )
    n_actions = int(venv.get_attr("n_actions", indices=[0])[0])
    return CombinationLockGuide(combinations[0], n_actions, epsilon=epsilon, seed=seed)


def mountain_car(venv: "VecEnv | None", power: float = 1.0) -> MountainCarEnergyGuide:
    """The energy-pumping controller for ``MountainCarContinuous-v0``."""
    return MountainCarEnergyGuide(power=power)


def bc_file(path: Path, venv: "VecEnv | None" = None, trusted: bool = False) -> "BCGuide":
    """A :class:`~sb3_jsrl.bc.BCGuide` file (safe to load whatever ``trusted`` says: tensors and JSON only)."""
    from sb3_jsrl.bc.guide import BCGuide

    return BCGuide.load(path)


def iql_file(path: Path, venv: "VecEnv | None" = None, trusted: bool = False) -> Any:
    """A saved :class:`~sb3_jsrl.iql.IQL` model, loaded the safe way (no unpickling) unless ``trusted``."""
    from sb3_jsrl.common.model_loading import load_model
    from sb3_jsrl.iql import IQL

    return load_model(IQL, path, env=venv, trusted=trusted)


def qtopt_file(path: Path, venv: "VecEnv | None" = None, trusted: bool = False) -> Any:
    """A saved :class:`~sb3_jsrl.qtopt.QTOpt` model, loaded the safe way (no unpickling) unless ``trusted``."""
    from sb3_jsrl.common.model_loading import load_model
    from sb3_jsrl.qtopt import QTOpt

    return load_model(QTOpt, path, env=venv, trusted=trusted)


NAMED_GUIDES: dict[str, Callable[..., Any]] = {
    "kuka_expert": expert,
    "expert": expert,
    "random": random,
    "combination_lock": combination_lock,
    "mountain_car": mountain_car,
}
GUIDE_KINDS: dict[str, Callable[..., Any]] = {"bc": bc_file, "iql": iql_file, "qtopt": qtopt_file}
