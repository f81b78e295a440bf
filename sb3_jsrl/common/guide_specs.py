"""
Guides named by plain strings, so that configuration files (the RL Zoo's ``hyperparams/*.yml``, sweep specs) and
command lines can choose a guide. One grammar:

- ``"KIND:path"`` or ``"KIND:path?key=value&..."``: a guide loaded from a file. ``KIND`` is an SB3 or sb3-contrib
  algorithm name in any case (``SAC``, ``tqc``, ``QRDQN``, ...: a saved model) or a registered file kind
  (:func:`register_guide_kind`; the package registers ``bc`` and ``iql``);
- ``"name"`` or ``"name?key=value&..."``: a scripted guide registered with :func:`register_guide` (the package
  registers ``kuka_expert``, ``expert``, ``random``, ``combination_lock``, ``mountain_car``).

Values are read as Python literals (``0.1``, ``3``, ``True``, ``None``, ``'text'``); anything else stays a string.
``trusted=True`` (``"sac:model.zip?trusted=True"``) lets a file kind run code from the file, which the safe default
never does. Relative paths resolve against ``base_dir``, which defaults to the current working directory, as the RL
Zoo resolves every path it is given.

This module is the mechanism only: the rooms above the core fill the registry (``sb3_jsrl.registration``).
"""

import ast
import contextlib
import contextvars
import inspect
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecEnv

# SB3 is imported where a guide is loaded: registering guides (`import sb3_jsrl`) does not import torch.

#: ``factory(venv, **kwargs) -> guide``; ``venv`` is the VecEnv the guide will act in, or ``None`` when unknown.
GuideFactory = Callable[..., Any]
#: ``loader(path, venv=..., trusted=..., **kwargs) -> guide`` for a file kind.
GuideLoader = Callable[..., Any]

_FORBIDDEN_NAME_CHARACTERS = (":", "?", "&", "=", "/", "\\")
# Whether a spec's own ``?trusted=True`` counts; not where the spec comes from a file its user did not write.
_SPEC_MAY_OPT_IN: contextvars.ContextVar[bool] = contextvars.ContextVar("spec_may_opt_in", default=True)
_NAMED: dict[str, GuideFactory] = {}
_KINDS: dict[str, GuideLoader] = {}


@contextlib.contextmanager
def specs_may_not_opt_in() -> Iterator[None]:
    """
    Within this context, :func:`load_guide` refuses a spec that gives ``trusted=True`` itself: for specs read from
    files the user did not write (``jsrl-zoo`` without ``--trusted`` reads a run folder's ``config.yml``), where the
    opt-in would be the file's, not the user's. The ``trusted`` argument of :func:`load_guide` still counts.
    """
    token = _SPEC_MAY_OPT_IN.set(False)
    try:
        yield
    finally:
        _SPEC_MAY_OPT_IN.reset(token)


def _check_name(name: str, what: str) -> None:
    if not isinstance(name, str) or name == "" or any(char in name for char in _FORBIDDEN_NAME_CHARACTERS):
        raise ValueError(f"A {what} must be a non-empty string without any of {_FORBIDDEN_NAME_CHARACTERS}, got {name!r}")


def register_guide(name: str, factory: GuideFactory) -> None:
    """
    Make a scripted guide available by name, for specs like ``"name"`` or ``"name?key=value"``.

    :param name: the guide's name (no ``: ? & = /`` characters; must not be taken already)
    :param factory: called as ``factory(venv, **kwargs)`` with the VecEnv the guide will act in (``None`` when
        unknown) and the spec's keyword arguments; returns a guide (see :class:`~sb3_jsrl.JSRLVecEnvWrapper`)
    """
    _check_name(name, "guide name")
    if not callable(factory):
        raise TypeError(f"factory must be callable as factory(venv, **kwargs), got {type(factory).__name__}")
    if name in _NAMED:
        raise ValueError(f"A guide named {name!r} is registered already ({_NAMED[name]!r})")
    _NAMED[name] = factory


def register_guide_kind(kind: str, loader: GuideLoader) -> None:
    """
    Make guides of a file kind loadable by spec, ``"kind:path?key=value"``.

    :param kind: the prefix, in lower case (must not be taken already, nor be an SB3 / sb3-contrib algorithm name:
        a spec that starts with such a kind is refused, and checked only then, so that registering imports no SB3)
    :param loader: called as ``loader(path, venv=venv, trusted=trusted, **kwargs)`` with the resolved file path;
        returns a guide; it must not run code from the file unless ``trusted`` is true
    """
    _check_name(kind, "guide kind")
    if not callable(loader):
        raise TypeError(
            f"loader must be callable as loader(path, venv=..., trusted=..., **kwargs), got {type(loader).__name__}"
        )
    if kind != kind.lower():
        raise ValueError(f"A guide kind is written in lower case, got {kind!r}")
    if kind in _KINDS:
        raise ValueError(f"The guide kind {kind!r} is taken already")
    _KINDS[kind] = loader


def registered_guides() -> list[str]:
    """:return: the names of the registered scripted guides, sorted"""
    return sorted(_NAMED)


def registered_guide_kinds() -> list[str]:
    """:return: the registered file kinds, sorted (SB3 / sb3-contrib algorithm names come on top of these)"""
    return sorted(_KINDS)


def algorithm_classes() -> dict[str, type["BaseAlgorithm"]]:
    """:return: SB3's and sb3-contrib's algorithm classes by lower-case name (``"sac"``, ``"qrdqn"``, ...)"""
    import sb3_contrib
    import stable_baselines3
    from stable_baselines3.common.base_class import BaseAlgorithm

    classes: dict[str, type[BaseAlgorithm]] = {}
    for module in (stable_baselines3, sb3_contrib):
        for class_name in module.__all__:
            candidate = getattr(module, class_name)
            if isinstance(candidate, type) and issubclass(candidate, BaseAlgorithm):
                classes[class_name.lower()] = candidate
    return classes


def _resolve_path(path: str, base_dir: str | None, spec: str) -> Path:
    if path == "":
        raise ValueError(f"The guide spec {spec!r} names no file after the ':'")
    resolved = Path(path).expanduser()
    if not resolved.is_absolute():
        resolved = Path(base_dir if base_dir is not None else Path.cwd()) / resolved
    if not resolved.is_file():
        where = "the current working directory" if base_dir is None else f"base_dir {base_dir!r}"
        raise FileNotFoundError(f"The guide spec {spec!r} names {str(resolved)!r}, which is not a file (relative to {where})")
    return resolved


def _parse_kwargs(query: str, spec: str) -> dict[str, Any]:
    kwargs: dict[str, Any] = {}
    if query == "":
        return kwargs
    for item in query.split("&"):
        key, separator, text = item.partition("=")
        if separator == "" or not key.isidentifier():
            raise ValueError(f"The guide spec {spec!r} has {item!r} where key=value was expected")
        if key in kwargs:
            raise ValueError(f"The guide spec {spec!r} gives {key!r} twice")
        try:
            kwargs[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            kwargs[key] = text
    return kwargs


def _call_checked(function: Callable[..., Any], spec: str, what: str, *args: Any, **kwargs: Any) -> Any:
    signature = inspect.signature(function)
    try:
        signature.bind(*args, **kwargs)
    except TypeError as error:
        parameters = [name for name in signature.parameters if name not in ("venv", "path")]
        raise ValueError(f"The guide spec {spec!r} does not fit {what} (parameters {parameters}): {error}") from error
    return function(*args, **kwargs)


def _load_model_file(algorithm: type["BaseAlgorithm"]) -> GuideLoader:
    def load(path: Path, venv: "VecEnv | None" = None, trusted: bool = False) -> "BaseAlgorithm":
        from sb3_jsrl.common.model_loading import load_model

        return load_model(algorithm, path, env=venv, trusted=trusted)

    return load


def guide_file(spec: str, base_dir: str | None = None) -> Path | None:
    """
    :param spec: a guide spec (see :func:`load_guide`)
    :param base_dir: folder that relative paths resolve against (default: the current working directory)
    :return: the file a ``"KIND:path"`` spec names, resolved as :func:`load_guide` resolves it; ``None`` for a
        scripted guide (``"name"``)
    :raises FileNotFoundError: for a file that does not exist
    """
    if not isinstance(spec, str):
        raise TypeError(f"A guide spec must be a string, got {type(spec).__name__}")
    head = spec.partition("?")[0]
    _, separator, path = head.partition(":")
    return _resolve_path(path, base_dir, spec) if separator else None


def load_guide(spec: str, base_dir: str | None = None, venv: "VecEnv | None" = None, trusted: bool = False) -> Any:
    """
    Build the guide a spec string names (see this module's docstring for the grammar).

    :param spec: ``"KIND:path"``, ``"KIND:path?key=value&..."``, ``"name"`` or ``"name?key=value&..."``
    :param base_dir: folder that relative paths resolve against (default: the current working directory)
    :param venv: the VecEnv the guide will act in (scripted guides may read it; model files are checked against it)
    :param trusted: let a file kind run code from the file (``?trusted=True`` in the spec does the same)
    :return: a guide that :class:`~sb3_jsrl.common.guides.GuideAdapter` accepts
    :raises ValueError: for a malformed spec, an unknown name or kind, or options the guide does not take
    :raises FileNotFoundError: for a file that does not exist
    """
    if not isinstance(spec, str):
        raise TypeError(f"A guide spec must be a string, got {type(spec).__name__}")
    if spec.strip() == "":
        raise ValueError("A guide spec must not be empty")
    head, _, query = spec.partition("?")
    kwargs = _parse_kwargs(query, spec)
    kind, separator, path = head.partition(":")
    if separator == "":
        if head not in _NAMED:
            raise ValueError(
                f"Unknown guide {head!r} in spec {spec!r}: registered guides are {registered_guides()}; files are "
                f"given as 'KIND:path' with KIND one of {registered_guide_kinds()} or an SB3 / sb3-contrib algorithm"
            )
        return _call_checked(_NAMED[head], spec, f"guide {head!r}", venv, **kwargs)
    algorithms = algorithm_classes()
    if kind.lower() in _KINDS and kind.lower() in algorithms:
        raise ValueError(
            f"The guide spec {spec!r} starts with {kind!r}, which names both a registered guide kind and an SB3 / "
            "sb3-contrib algorithm: register the kind under another name"
        )
    if kind.lower() in _KINDS:
        loader = _KINDS[kind.lower()]
    elif kind.lower() in algorithms:
        loader = _load_model_file(algorithms[kind.lower()])
    else:
        names = sorted(algorithm.__name__ for algorithm in algorithms.values())
        raise ValueError(
            f"The guide spec {spec!r} starts with {kind!r}, which is neither a registered guide kind "
            f"({registered_guide_kinds()}) nor an SB3 / sb3-contrib algorithm ({names})"
        )
    if not isinstance(kwargs.get("trusted", False), bool):
        raise ValueError(f"The guide spec {spec!r} gives trusted={kwargs['trusted']!r}, expected True or False")
    if kwargs.get("trusted") and not trusted and not _SPEC_MAY_OPT_IN.get():
        raise ValueError(
            f"The guide spec {spec!r} gives trusted=True itself, which is refused here: a spec read from a file cannot "
            "opt in for you. Pass --trusted (trusted=True) yourself only if you trust the file it names"
        )
    kwargs["trusted"] = kwargs.get("trusted", False) or trusted
    return _call_checked(loader, spec, f"kind {kind!r}", _resolve_path(path, base_dir, spec), venv=venv, **kwargs)
