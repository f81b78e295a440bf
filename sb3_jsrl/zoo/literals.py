"""
The RL Zoo's Python-valued strings (``policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"``), read
without ``eval``: rl_zoo3 ``eval``s them, so a hyperparameter file could run any code. :func:`evaluate_zoo_string`
accepts the forms the zoo's own files and the package's use (numbers, strings, booleans, ``None``, lists, tuples,
dicts, ``dict(key=value, ...)``, unary minus, and names of classes: ``nn.ReLU`` / ``th.nn.ReLU`` / ``torch.nn.ReLU``
from ``torch.nn``, ``th.optim.Adam`` from ``torch.optim``, SB3's ``RMSpropTFLike``, ``HerReplayBuffer`` and
features extractors) and refuses anything else, naming the opt-in ``--trusted``.
"""

import ast
from typing import Any

import torch as th
from stable_baselines3 import HerReplayBuffer
from torch import nn

from sb3_jsrl.common.model_loading import EXTRACTOR_CLASSES, OPTIMIZER_CLASSES

__all__ = ["evaluate_zoo_string"]

#: Classes named without a module, as rl_zoo3's ``eval`` finds them in its own namespace (or sb3-jsrl's).
_BARE_CLASSES: tuple[type, ...] = (*EXTRACTOR_CLASSES, *OPTIMIZER_CLASSES, HerReplayBuffer)
BARE_NAMES: dict[str, type] = {cls.__name__: cls for cls in _BARE_CLASSES}
_MODULES: dict[str, tuple[Any, type]] = {
    "nn": (nn, nn.Module),
    "th.nn": (nn, nn.Module),
    "torch.nn": (nn, nn.Module),
    "th.optim": (th.optim, th.optim.Optimizer),
    "torch.optim": (th.optim, th.optim.Optimizer),
}


class _Refused(ValueError):
    pass


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        prefix = _dotted(node.value)
        return None if prefix is None else f"{prefix}.{node.attr}"
    return None


def _class(node: ast.expr) -> type:
    name = _dotted(node)
    if name is None:
        raise _Refused(f"{ast.unparse(node)!r}")
    if name in BARE_NAMES:
        return BARE_NAMES[name]
    module_name, _, attribute = name.rpartition(".")
    if module_name in _MODULES:
        module, base = _MODULES[module_name]
        candidate = getattr(module, attribute, None)
        if isinstance(candidate, type) and issubclass(candidate, base):
            return candidate
    raise _Refused(f"the name {name!r}")


def _value(node: ast.expr) -> Any:
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str, bool, type(None))):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        operand = _value(node.operand)
        if isinstance(operand, (int, float)) and not isinstance(operand, bool):
            return -operand if isinstance(node.op, ast.USub) else operand
    elif isinstance(node, ast.List):
        return [_value(item) for item in node.elts]
    elif isinstance(node, ast.Tuple):
        return tuple(_value(item) for item in node.elts)
    elif isinstance(node, ast.Dict):
        if any(key is None for key in node.keys):
            raise _Refused("'**' in a dict")
        return {_value(key): _value(value) for key, value in zip(node.keys, node.values, strict=True)}  # type: ignore[arg-type]
    elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        if any(keyword.arg is None for keyword in node.keywords):
            raise _Refused("'**' in dict()")
        return {keyword.arg: _value(keyword.value) for keyword in node.keywords}
    elif isinstance(node, (ast.Name, ast.Attribute)):
        return _class(node)
    raise _Refused(f"{ast.unparse(node)!r}")


def evaluate_zoo_string(text: str, key: str) -> Any:
    """
    :param text: a Python-valued string of a zoo hyperparameter file, e.g. ``"dict(net_arch=[64, 64])"``
    :param key: its key, for the message (e.g. ``"policy_kwargs"``)
    :return: the value rl_zoo3's ``eval`` would give, for the accepted forms (see the module docstring)
    :raises ValueError: for anything else, naming what was refused and the opt-in ``--trusted``
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as error:
        raise ValueError(f"{key}: {text!r} is not a Python expression ({error.msg})") from error
    try:
        return _value(tree.body)
    except _Refused as refused:
        raise ValueError(
            f"{key}: {text!r} holds {refused}, which jsrl-zoo does not evaluate: it reads numbers, strings, booleans, "
            "None, lists, tuples, dicts, dict(...), and class names from torch.nn (nn.ReLU), torch.optim (th.optim.Adam) "
            f"and {sorted(BARE_NAMES)}. Pass --trusted to let rl_zoo3 eval it (runs code from the file)"
        ) from None
