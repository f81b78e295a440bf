"""
The files of an RL Zoo run read without running code from them: its YAML (``config.yml``, ``args.yml``) with a safe
loader, its ``vecnormalize.pkl`` with an unpickler that builds only the classes such a file holds, and its saved
hyperparameters with the restricted evaluator of :mod:`sb3_jsrl.zoo.literals`.
"""

import importlib
import os
import pickle
import sys
from typing import IO, Any

import gymnasium as gym
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize

from sb3_jsrl.zoo.literals import evaluate_zoo_string

__all__ = ["ZooYamlLoader", "check_named_classes", "load_vec_normalize", "read_zoo_yaml", "saved_hyperparams"]

_OPT_IN = "pass --trusted to read it as rl_zoo3 does (runs code from the file) only if you trust it"


class ZooYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader, plus the two Python tags the zoo writes itself: tuples and ordered mappings."""


def _tuple(loader: yaml.SafeLoader, node: yaml.Node) -> tuple:
    return tuple(loader.construct_sequence(node, deep=True))  # type: ignore[arg-type]


def _ordered_mapping(loader: yaml.SafeLoader, node: yaml.Node) -> dict[Any, Any]:
    # yaml.dump(OrderedDict(...)) writes the constructor's one argument: a list of [key, value] pairs.
    arguments = loader.construct_sequence(node, deep=True)  # type: ignore[arg-type]
    if len(arguments) != 1 or not all(isinstance(pair, list) and len(pair) == 2 for pair in arguments[0]):
        raise yaml.constructor.ConstructorError(None, None, "an OrderedDict that is not a list of pairs", node.start_mark)
    return dict(arguments[0])


ZooYamlLoader.add_constructor("tag:yaml.org,2002:python/tuple", _tuple)
ZooYamlLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_mapping)


def read_zoo_yaml(stream: IO[str] | str, name: str) -> Any:
    """
    :param stream: an open YAML file (or its text)
    :param name: the file, for the message
    :return: its content
    :raises ValueError: for a Python tag other than the zoo's own, or YAML that does not parse
    """
    try:
        return yaml.load(stream, Loader=ZooYamlLoader)  # a SafeLoader with two data-only constructors
    except yaml.YAMLError as error:
        raise ValueError(
            f"{name}: {' '.join(str(error).split())}: jsrl-zoo reads YAML without Python tags; {_OPT_IN}"
        ) from None


_VEC_NORMALIZE_GLOBALS = {
    ("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"),
    ("stable_baselines3.common.running_mean_std", "RunningMeanStd"),
    ("collections", "OrderedDict"),
    *((module, name) for module in ("numpy.core.multiarray", "numpy._core.multiarray") for name in ("_reconstruct", "scalar")),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    *(("gymnasium.spaces.box", "Box"), ("gymnasium.spaces.discrete", "Discrete"), ("gymnasium.spaces.dict", "Dict")),
    ("gymnasium.spaces.multi_discrete", "MultiDiscrete"),
    ("gymnasium.spaces.multi_binary", "MultiBinary"),
    # The spaces' random generators.
    ("numpy.random._pickle", "__generator_ctor"),
    ("numpy.random._pickle", "__bit_generator_ctor"),
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
    ("numpy.random.bit_generator", "SeedSequence"),
    *(("numpy.random._pcg64", "PCG64"), ("numpy.random._pcg64", "PCG64DXSM"), ("numpy.random._mt19937", "MT19937")),
    *(("numpy.random._philox", "Philox"), ("numpy.random._sfc64", "SFC64"), ("numpy.random._generator", "Generator")),
}


class _VecNormalizeUnpickler(pickle.Unpickler):
    def __init__(self, file: IO[bytes], name: str) -> None:
        super().__init__(file)
        self.name = name

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in _VEC_NORMALIZE_GLOBALS:
            raise ValueError(
                f"{self.name} names {module}.{name}, which a VecNormalize file never holds (only its statistics, "
                f"spaces and settings): {_OPT_IN}"
            )
        return super().find_class(module, name)


def load_vec_normalize(path: str | os.PathLike, venv: VecEnv) -> VecNormalize:
    """
    ``VecNormalize.load`` without running code from the file: the unpickler builds only numpy arrays, SB3's
    ``VecNormalize`` and ``RunningMeanStd``, gymnasium spaces and their random generators.

    :param path: a ``vecnormalize.pkl`` written by ``VecNormalize.save``
    :param venv: the VecEnv to wrap
    :return: the ``VecNormalize`` with the saved statistics
    :raises ValueError: if the file names any other class or is not a ``VecNormalize`` file
    """
    name = os.fspath(path)
    with open(path, "rb") as file_handler:
        try:
            vec_normalize = _VecNormalizeUnpickler(file_handler, name).load()
        except (pickle.UnpicklingError, EOFError, TypeError, AttributeError) as error:
            raise ValueError(f"{name} is not a VecNormalize file: {error}") from error
    if not isinstance(vec_normalize, VecNormalize):
        raise ValueError(f"{name} holds a {type(vec_normalize).__name__}, not a VecNormalize")
    vec_normalize.set_venv(venv)
    return vec_normalize


#: Packages whose modules a configuration may name (imported if need be): library code, installed with the package.
TRUSTED_PACKAGES = ("gymnasium", "stable_baselines3", "sb3_contrib", "rl_zoo3", "sb3_jsrl")
#: The keys by which rl_zoo3 imports and calls a class a configuration names, with the base class each must have.
NAMED_CLASS_KEYS: dict[str, type] = {
    "env_wrapper": gym.Wrapper,
    "vec_env_wrapper": VecEnvWrapper,
    "callback": BaseCallback,
    "policy": BasePolicy,
}


def _named_class(name: str) -> Any:
    module_name, _, class_name = name.rpartition(".")
    if module_name not in sys.modules and module_name.split(".")[0] in TRUSTED_PACKAGES:
        try:
            importlib.import_module(module_name)
        except ImportError:
            return None
    return getattr(sys.modules.get(module_name), class_name, None)


def check_named_classes(hyperparams: dict[str, Any], where: str) -> None:
    """
    The classes a configuration names by import path (``env_wrapper``, ``vec_env_wrapper``, ``callback``, a
    ``policy`` with a dot), which rl_zoo3 imports and calls: each must be a class of the key's kind (a gymnasium
    wrapper, an SB3 VecEnv wrapper, callback or policy) from one of :data:`TRUSTED_PACKAGES` or from a module this
    process has imported already (``--gym-packages`` imports one first), so the file can neither import a module of
    its choosing nor call a function.

    :param hyperparams: the hyperparameters of one entry
    :param where: the file, for the message
    :raises ValueError: naming the first name that is not such a class
    """
    for key, base in NAMED_CLASS_KEYS.items():
        value = hyperparams.get(key)
        if key == "policy" and not (isinstance(value, str) and "." in value):
            continue  # an alias such as MlpPolicy, which the algorithm resolves
        for item in value if isinstance(value, list) else [] if value is None else [value]:
            name = next(iter(item)) if isinstance(item, dict) and len(item) == 1 else item
            candidate = _named_class(name) if isinstance(name, str) and "." in name else None
            if not (isinstance(candidate, type) and issubclass(candidate, base)):
                raise ValueError(
                    f"{where}: {key} names {name!r}, which is not a {base.__name__} class of {', '.join(TRUSTED_PACKAGES)} "
                    f"or of a module imported already (--gym-packages imports one): {_OPT_IN}"
                )


def saved_hyperparams(
    stats_path: str, norm_reward: bool = False, test_mode: bool = False
) -> tuple[dict[str, Any], str | None]:
    """
    rl_zoo3's ``get_saved_hyperparams`` (the hyperparameters ``enjoy`` reads from a run folder), with ``config.yml``
    read by :func:`read_zoo_yaml`, the classes it names checked by :func:`check_named_classes`, and a ``normalize`` string
    read by the restricted evaluator instead of ``eval``.

    :param stats_path: the run's ``<env>`` folder
    :param norm_reward: normalise rewards (with ``test_mode``)
    :param test_mode: ``enjoy``'s setting
    :return: the hyperparameters and ``stats_path``, or ``({}, None)`` if there is no such folder
    """
    if not os.path.isdir(stats_path):
        return {}, None
    config_file = os.path.join(stats_path, "config.yml")
    hyperparams: dict[str, Any] = {}
    if os.path.isfile(config_file):
        with open(config_file) as file_handler:
            hyperparams = read_zoo_yaml(file_handler, config_file)
        if not isinstance(hyperparams, dict):
            raise ValueError(f"{config_file} is not a mapping of hyperparameters")
        check_named_classes(hyperparams, config_file)
        hyperparams["normalize"] = hyperparams.get("normalize", False)
    else:
        hyperparams["normalize"] = os.path.isfile(os.path.join(stats_path, "obs_rms.pkl"))
    normalize = hyperparams["normalize"]
    if normalize:
        if isinstance(normalize, str):
            normalize_kwargs = evaluate_zoo_string(normalize, f"{config_file}: normalize")
            if test_mode:
                normalize_kwargs["norm_reward"] = norm_reward
        elif isinstance(normalize, dict):
            normalize_kwargs = normalize
        else:
            normalize_kwargs = {"norm_obs": normalize, "norm_reward": norm_reward}
        hyperparams["normalize_kwargs"] = normalize_kwargs
    return hyperparams, stats_path
