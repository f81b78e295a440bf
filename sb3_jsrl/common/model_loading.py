"""
Loading SB3 / sb3-contrib model zips without running code from the file.

SB3's ``load`` unpickles (cloudpickle) every field of the zip's ``data`` JSON that was not plain JSON when saved: the
spaces, the policy class, schedules, ``policy_kwargs`` holding classes. A crafted zip therefore runs any code it likes
on ``load``. :func:`load_model` rebuilds the model from what needs no code instead: the plain JSON fields, the weights
(read with ``torch.load(weights_only=True)``), the spaces of the env the model will act in, the algorithm's own policy
class for the saved one, and classes in ``policy_kwargs`` looked up in a fixed table (:data:`KNOWN_CLASSES`). A file
that cannot be rebuilt that way is refused with an error naming the opt-in ``trusted=True``, which calls SB3's
``load``.
"""

import copy
import json
import os
import pickle
import re
import zipfile
from pathlib import Path
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_zip_file, recursive_setattr
from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike
from stable_baselines3.common.torch_layers import CombinedExtractor, FlattenExtractor, NatureCNN
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from sb3_jsrl.common.declared_sizes import check_declared_sizes, check_shapes_match, on_meta_device

__all__ = ["ACTIVATION_CLASSES", "EXTRACTOR_CLASSES", "KNOWN_CLASSES", "OPTIMIZER_CLASSES", "load_model", "read_plain_fields"]

AlgorithmT = TypeVar("AlgorithmT", bound=BaseAlgorithm)

#: Activations a file may name (torch.nn's element-wise activations).
ACTIVATION_CLASSES: tuple[type[nn.Module], ...] = (
    nn.CELU,
    nn.ELU,
    nn.GELU,
    nn.Hardswish,
    nn.Hardtanh,
    nn.Identity,
    nn.LeakyReLU,
    nn.LogSigmoid,
    nn.Mish,
    nn.PReLU,
    nn.ReLU,
    nn.ReLU6,
    nn.SELU,
    nn.SiLU,
    nn.Sigmoid,
    nn.Softplus,
    nn.Softsign,
    nn.Tanh,
    nn.Tanhshrink,
)
#: Features extractors a file may name (SB3's own).
EXTRACTOR_CLASSES: tuple[type[nn.Module], ...] = (FlattenExtractor, NatureCNN, CombinedExtractor)
#: Optimizers a file may name (torch's and SB3's TF-like RMSprop).
OPTIMIZER_CLASSES: tuple[type[th.optim.Optimizer], ...] = (
    th.optim.Adam,
    th.optim.AdamW,
    th.optim.Adamax,
    th.optim.NAdam,
    th.optim.RAdam,
    th.optim.RMSprop,
    th.optim.SGD,
    RMSpropTFLike,
)
#: Every class a file may name; nothing else is ever imported or built from a name in a file.
KNOWN_CLASSES: tuple[type, ...] = ACTIVATION_CLASSES + EXTRACTOR_CLASSES + OPTIMIZER_CLASSES

# SB3's data_to_json writes str(value) for the non-JSON first-level items of a pickled dict: "<class 'mod.Name'>".
_CLASSES_BY_REPR: dict[str, type] = {str(cls): cls for cls in KNOWN_CLASSES}
_SERIALIZED = ":serialized:"
_ACTING_BUFFER: dict[str, Any] = {
    "buffer_size": 1,
    "replay_buffer_class": None,
    "replay_buffer_kwargs": {},
    "optimize_memory_usage": False,
}
_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")
_NUMBER = re.compile(r"[-+]?inf|[-+]?nan|[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?")
_OPT_IN = "load it with trusted=True (spec '...?trusted=True', command line --trusted) only if you trust the file"


def _untrusted(path: str | os.PathLike, problem: str) -> ValueError:
    return ValueError(f"{os.fspath(path)}: {problem}, which only unpickling could restore: {_OPT_IN}")


def _read_data(path: str | os.PathLike) -> dict[str, Any]:
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            if "data" not in names or "policy.pth" not in names:
                raise ValueError(
                    f"{os.fspath(path)} is not an SB3 model file: the zip has {sorted(names)}, "
                    "expected 'data' and 'policy.pth'"
                )
            text = archive.read("data").decode("utf-8")
    except FileNotFoundError as error:
        raise FileNotFoundError(f"{os.fspath(path)}: no such model file") from error
    except (zipfile.BadZipFile, EOFError, OSError) as error:
        raise ValueError(f"{os.fspath(path)} is not an SB3 model file (not a readable zip archive: {error})") from error
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{os.fspath(path)} is not an SB3 model file: its 'data' is not JSON ({error})") from error
    if not isinstance(data, dict):
        raise ValueError(f"{os.fspath(path)} is not an SB3 model file: its 'data' is not a JSON object")
    return data


def _is_serialized(item: Any) -> bool:
    return isinstance(item, dict) and _SERIALIZED in item


def read_plain_fields(path: str | os.PathLike) -> dict[str, Any]:
    """
    :param path: a model ``.zip`` written by SB3's ``save``
    :return: the fields of its ``data`` that SB3 wrote as plain JSON (``buffer_size``, ``num_timesteps``, ...), read
        with ``zipfile`` and ``json`` only; the pickled ones are left out
    :raises ValueError: if the file is not an SB3 model file
    """
    return {key: value for key, value in _read_data(path).items() if not _is_serialized(value)}


def _described_class_matches(description: dict[str, Any], cls: type) -> bool:
    """Whether the JSON that SB3 writes beside a pickled class (its module and ``__dict__`` reprs) describes ``cls``."""
    if description.get("__module__") != cls.__module__:
        return False
    init = description.get("__init__")
    if isinstance(init, str) and "__init__" in cls.__dict__:
        return _ADDRESS.sub("", init) == _ADDRESS.sub("", str(cls.__dict__["__init__"]))
    return description.get("__doc__") == cls.__doc__


def _policy_class(algorithm: type[BaseAlgorithm], data: dict[str, Any], path: str | os.PathLike) -> type[BasePolicy]:
    saved = data.get("policy_class")
    if isinstance(saved, str) and saved in algorithm.policy_aliases:
        return algorithm.policy_aliases[saved]
    if isinstance(saved, dict):
        matches = [cls for cls in algorithm.policy_aliases.values() if _described_class_matches(saved, cls)]
        if len(matches) == 1:
            return matches[0]
    name = saved.get("__init__", saved.get(":type:")) if isinstance(saved, dict) else saved
    raise _untrusted(
        path,
        f"the policy class ({name!r}) is not one of {algorithm.__name__}'s own ({sorted(algorithm.policy_aliases)})",
    )


def _policy_kwargs(data: dict[str, Any], path: str | os.PathLike) -> dict[str, Any]:
    saved = data.get("policy_kwargs", {})
    if not _is_serialized(saved):
        if not isinstance(saved, dict):
            raise ValueError(f"{os.fspath(path)}: policy_kwargs is {saved!r}, expected a JSON object")
        return dict(saved)
    kwargs: dict[str, Any] = {}
    for key, value in saved.items():
        if key.startswith(":"):
            continue
        if isinstance(value, str):
            # SB3 wrote the repr of a value that is not JSON: only a known class can be rebuilt from it.
            if value not in _CLASSES_BY_REPR:
                raise _untrusted(path, f"policy_kwargs[{key!r}] is {value!r}, not a known activation, extractor or optimizer")
            kwargs[key] = _CLASSES_BY_REPR[value]
        else:
            kwargs[key] = value
    return kwargs


def _bounds_match(text: Any, values: np.ndarray) -> bool:
    if not isinstance(text, str) or "..." in text:
        # Not written, or numpy shortened a large array: the weights check below is what remains.
        return True
    numbers = np.array([float(number) for number in _NUMBER.findall(text)])
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    return numbers.shape == flat.shape and bool(np.allclose(numbers, flat, rtol=1e-6, atol=0.0, equal_nan=True))


def _space_mismatch(description: Any, space: spaces.Space) -> str | None:
    """:return: what differs between the JSON SB3 wrote beside a pickled space and ``space``, ``None`` if nothing"""
    if not isinstance(description, dict):
        return None
    saved_type = description.get(":type:")
    if saved_type is not None and saved_type != str(type(space)):
        return f"saved {saved_type}, the env has {type(space)}"
    shape = description.get("_shape")
    if isinstance(shape, list) and tuple(shape) != space.shape:
        return f"saved shape {tuple(shape)}, the env has {space.shape}"
    dtype = description.get("dtype")
    if isinstance(dtype, str) and dtype != str(space.dtype):
        return f"saved dtype {dtype}, the env has {space.dtype}"
    if isinstance(space, spaces.Discrete) and str(description.get("n", space.n)) != str(space.n):
        return f"saved n={description['n']}, the env has n={space.n}"
    if isinstance(space, spaces.Box):
        for bound in ("low", "high"):
            if not _bounds_match(description.get(bound), getattr(space, bound)):
                return f"saved {bound}={description[bound]}, the env has {bound}={getattr(space, bound)}"
    if isinstance(space, spaces.Dict) and isinstance(description.get("spaces"), str):
        text = description["spaces"]
        missing = [key for key in space.spaces if f"'{key}': " not in text]
        if missing:
            return f"the env's keys {missing} are not among the saved ones ({text})"
    return None


def _env_spaces(algorithm: type[BaseAlgorithm], env: gym.Env | VecEnv) -> tuple[spaces.Space, spaces.Space]:
    """The spaces the model sees in ``env``: SB3's own wrapping, so images are channel-first as in training."""
    wrapped = algorithm._wrap_env(env, verbose=0, monitor_wrapper=False)  # type: ignore[arg-type]
    return wrapped.observation_space, wrapped.action_space


def _check_plain_fields(plain: dict[str, Any], model: BaseAlgorithm, path: str | os.PathLike) -> None:
    """The JSON fields SB3 would set on the model: none that its ``save`` never writes, a learning rate SB3 can use."""
    excluded = sorted(set(plain) & set(model._excluded_save_params()))
    if excluded:
        raise ValueError(
            f"{os.fspath(path)}: its data holds {excluded}, which SB3's save never writes (the device is the loader's "
            "device= argument): the file was edited or made by hand"
        )
    rate = plain.get("learning_rate", 0.0)
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not np.isfinite(rate) or rate < 0:
        raise ValueError(
            f"{os.fspath(path)}: its data has learning_rate {rate!r}, expected a finite number >= 0 (a schedule is "
            "stored pickled, and the safe path keeps the algorithm's default for it)"
        )


def _load_safely(
    algorithm: type[AlgorithmT],
    path: Path,
    env: gym.Env | VecEnv,
    device: th.device | str,
    kwargs: dict[str, Any],
) -> AlgorithmT:
    data = _read_data(path)
    observation_space, action_space = _env_spaces(algorithm, env)
    for key, space in (("observation_space", observation_space), ("action_space", action_space)):
        mismatch = _space_mismatch(data.get(key), space)
        if mismatch is not None:
            raise ValueError(f"The model {os.fspath(path)} does not fit the env's {key}: {mismatch}")
    policy_class = _policy_class(algorithm, data, path)
    policy_kwargs = _policy_kwargs(data, path)
    policy_kwargs.pop("device", None)
    # SB3 < 1.8 wrote net_arch as [dict(...)]; SB3's load converts it the same way.
    net_arch = policy_kwargs.get("net_arch")
    if isinstance(net_arch, list) and net_arch and isinstance(net_arch[0], dict):
        policy_kwargs["net_arch"] = net_arch[0]
    # Every other pickled field (schedules, noise, the last observation, episode buffers) only matters to training: the
    # model keeps the algorithm's defaults for it.
    plain = {key: value for key, value in data.items() if not _is_serialized(value) and key != "policy_class"}
    try:
        _, params, pytorch_variables = load_from_zip_file(path, load_data=False, device=device)
    except pickle.UnpicklingError as error:
        raise _untrusted(
            path, "a .pth file holds objects other than tensors (refused by torch.load(weights_only=True))"
        ) from error
    model = algorithm(policy=policy_class, env=env, device=device, _init_setup_model=False)  # type: ignore[call-arg]
    assert model.env is not None  # the constructor wraps the env it was given
    _check_plain_fields(plain, model, path)
    # As SB3's load(env=...) does: the env's number of sub-envs, and a reset before any training.
    plain.update(
        observation_space=observation_space,
        action_space=action_space,
        policy_kwargs=policy_kwargs,
        n_envs=model.env.num_envs,
        _last_obs=None,
    )
    model.__dict__.update(plain)
    model.__dict__.update(kwargs)
    stored_policy = params.get("policy")
    if not isinstance(stored_policy, dict) or not all(isinstance(value, th.Tensor) for value in stored_policy.values()):
        raise ValueError(f"{os.fspath(path)}: its policy.pth holds no state dict of tensors")
    check_declared_sizes(policy_kwargs, stored_policy, path)
    what = f"a {algorithm.__name__} {policy_class.__name__} for the env's spaces with the file's policy_kwargs"
    try:
        probe = copy.copy(model)
        probe.__dict__.update(buffer_size=1, replay_buffer_class=None, replay_buffer_kwargs={})
        on_meta_device(probe._setup_model)
    except (RuntimeError, ValueError, KeyError, TypeError, AssertionError) as error:
        raise ValueError(f"{os.fspath(path)}: its policy_kwargs {policy_kwargs} do not make {what}: {error}") from error
    check_shapes_match(probe.policy.state_dict(), stored_policy, path, what)
    try:
        model._setup_model()
        model.set_parameters(params, exact_match=True, device=device)
    except (RuntimeError, ValueError, KeyError, TypeError) as error:
        raise ValueError(
            f"The weights in {os.fspath(path)} do not fit a {algorithm.__name__} {policy_class.__name__} for the env's "
            f"spaces (observation {observation_space}, action {action_space}): {error}"
        ) from error
    for name, variable in (pytorch_variables or {}).items():
        if variable is None:  # as in SB3's load: e.g. SAC's log_ent_coef when the coefficient is fixed
            continue
        target: Any = model
        for attribute in name.split("."):
            target = getattr(target, attribute, None)
        if not (isinstance(variable, th.Tensor) and isinstance(target, th.Tensor) and target.shape == variable.shape):
            raise ValueError(f"{path}: pytorch_variables[{name!r}] is not a tensor variable of a {algorithm.__name__}")
        recursive_setattr(model, f"{name}.data", variable.data)
    if model.use_sde:
        model.policy.reset_noise()  # type: ignore[operator]
    return model


def load_model(
    algorithm: type[AlgorithmT],
    path: str | os.PathLike,
    *,
    env: gym.Env | VecEnv | None = None,
    device: th.device | str = "auto",
    trusted: bool = False,
    **kwargs: Any,
) -> AlgorithmT:
    """
    Load a model saved by SB3's ``save``, by default without unpickling anything from the file.

    The default (safe) path rebuilds the model from the zip's plain JSON fields, its weights
    (``torch.load(weights_only=True)``), the spaces of ``env`` (SB3 stores the spaces only pickled), the
    algorithm's own policy class for the saved one (``MlpPolicy``, ``CnnPolicy``, ``MultiInputPolicy``), and
    ``policy_kwargs`` whose classes are in :data:`KNOWN_CLASSES`. It predicts exactly as ``algorithm.load`` would.
    Training state that SB3 stores only pickled (learning-rate and exploration schedules, action noise, the last
    observation) keeps the algorithm's defaults, so load with ``trusted=True`` to continue training a model.
    As with ``algorithm.load(path, env=env)``, ``model.env`` is ``env`` wrapped as SB3 wraps it; its spaces are
    checked against what the file describes and against the shapes of the weights.

    :param algorithm: the model's class, e.g. ``SAC`` or ``sb3_contrib.TQC``
    :param path: the ``.zip`` written by ``save``
    :param env: the env (or VecEnv) the model will act in; required unless ``trusted``
    :param device: torch device for the model
    :param trusted: ``True`` calls ``algorithm.load`` (which unpickles, so runs code from the file): only for files
        you trust
    :param kwargs: attributes to override after loading, as in SB3's ``load``; off-policy models get
        ``buffer_size=1``, ``replay_buffer_class=None``, ``replay_buffer_kwargs={}``, ``optimize_memory_usage=False``
        unless given here, since a loaded model acts and does not train
    :return: the model
    :raises ValueError: for a file that is not an SB3 model, a model that does not fit ``env``, or a file that only
        unpickling could load (the message names ``trusted=True``)
    :raises FileNotFoundError: if there is no file at ``path``
    """
    if not (isinstance(algorithm, type) and issubclass(algorithm, BaseAlgorithm)):
        raise TypeError(f"algorithm must be an SB3 algorithm class such as SAC, got {algorithm!r}")
    if not isinstance(trusted, bool):
        raise TypeError(f"trusted must be a bool, got {trusted!r}")
    if env is not None and not isinstance(env, (gym.Env, VecEnv)):
        raise TypeError(f"env must be a gymnasium Env or an SB3 VecEnv, got {type(env).__name__}")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such model file")
    if issubclass(algorithm, OffPolicyAlgorithm):
        # A loaded model acts: a one-transition buffer spares the memory of the saved buffer size, and the automatic
        # buffer class spares HER's need of an env.
        kwargs = {**_ACTING_BUFFER, **kwargs}
    if trusted:
        return algorithm.load(path, env=env, device=device, **kwargs)
    if env is None:
        raise ValueError(
            f"Loading {os.fspath(path)} without unpickling needs the env the model will act in (SB3 stores the spaces "
            f"only pickled): pass env=, or {_OPT_IN}"
        )
    return _load_safely(algorithm, path, env, device, kwargs)
