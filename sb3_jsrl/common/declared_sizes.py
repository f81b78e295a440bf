"""
The sizes a file declares (a BC file's ``net_arch``, an SB3 zip's ``policy_kwargs``) checked against the shapes of
the weights it stores, before the network is built: a few bytes of JSON can otherwise declare a network of gigabytes,
allocated before the weights are found not to fit. The network is first built on torch's ``meta`` device, which
gives every parameter its shape and allocates no memory for it; a cheap bound on the declared integers comes first,
so that not even the meta build can be made arbitrarily large.
"""

import os
from collections.abc import Callable, Iterator, Mapping
from typing import Any, TypeVar

import torch as th
from torch.overrides import TorchFunctionMode

__all__ = ["check_declared_sizes", "check_shapes_match", "on_meta_device"]

BuiltT = TypeVar("BuiltT")


def _is_size(key: str) -> bool:
    # net_arch and SB3's size arguments (features_dim, cnn_output_dim, lstm_hidden_size, n_lstm_layers, n_critics,
    # n_quantiles); other integers (CrossQ's renorm_warmup_steps, ...) size no tensor.
    return key == "net_arch" or key.endswith(("_dim", "_size", "_layers")) or key in ("n_critics", "n_quantiles")


def _sizes(value: Any, path: str, is_size: bool) -> Iterator[tuple[str, int]]:
    if isinstance(value, bool):
        return
    if isinstance(value, int) and is_size:
        yield path, value
    elif isinstance(value, Mapping):
        for key, item in value.items():
            yield from _sizes(item, f"{path}[{key!r}]", is_size or _is_size(str(key)))
    elif isinstance(value, (list, tuple)) and is_size:
        yield f"len({path})", len(value)
        for index, item in enumerate(value):
            yield from _sizes(item, f"{path}[{index}]", is_size)


def check_declared_sizes(declared: Mapping[str, Any], weights: Mapping[str, th.Tensor], path: str | os.PathLike) -> None:
    """
    A layer is never wider than the widest stored tensor, and a network never has more layers (or critics, or list
    entries) than the file has tensors: any size the file declares (``net_arch`` and the size arguments of SB3's
    policies and extractors, at any depth) above both bounds is refused.

    :param declared: the file's declarations (e.g. ``{"net_arch": [64, 64], "n_critics": 2}``)
    :param weights: the tensors the file stores
    :param path: the file, for the message
    :raises ValueError: naming the first declaration that no stored tensor can match
    """
    widest = max((max(tensor.shape, default=1) for tensor in weights.values()), default=0)
    bound = max(widest, len(weights))
    for key, item in declared.items():
        for name, value in _sizes(item, key, _is_size(key)):
            if value > bound:
                raise ValueError(
                    f"{os.fspath(path)} declares {name} = {value}, but its largest stored tensor dimension is {widest} "
                    f"and it stores {len(weights)} tensors: the declaration does not describe the stored weights "
                    "(refused before building the network)"
                )


class _StayOnMeta(TorchFunctionMode):
    # SB3 moves sub-networks to the policy's device, which is the CPU while the policy has no parameters yet; a
    # meta tensor cannot be copied anywhere, so ``.to`` leaves it where it is.
    def __torch_function__(self, func: Any, types: Any, args: Any = (), kwargs: Any = None) -> Any:
        if func is th.Tensor.to and args and isinstance(args[0], th.Tensor) and args[0].is_meta:
            return args[0]
        return func(*args, **(kwargs or {}))


def on_meta_device(build: Callable[[], BuiltT]) -> BuiltT:
    """
    :param build: makes a network (an ``nn.Module``, an SB3 model's ``_setup_model``)
    :return: what ``build`` returns, its tensors on the ``meta`` device: shapes without memory
    """
    with th.device("meta"), _StayOnMeta():
        return build()


def check_shapes_match(
    built: Mapping[str, th.Tensor], stored: Mapping[str, th.Tensor], path: str | os.PathLike, what: str
) -> None:
    """
    :param built: the state dict of the network the file declares (built with :func:`on_meta_device`)
    :param stored: the tensors the file stores
    :param path: the file, for the message
    :param what: the network, for the message (e.g. ``"a SAC MlpPolicy for the env's spaces"``)
    :raises ValueError: naming the tensors that are missing, unexpected, or of another shape
    """
    missing = sorted(set(built) - set(stored))
    unexpected = sorted(set(stored) - set(built))
    different = [
        f"{name}: declared {tuple(built[name].shape)}, stored {tuple(stored[name].shape)}"
        for name in sorted(set(built) & set(stored))
        if tuple(built[name].shape) != tuple(stored[name].shape)
    ]
    if missing or unexpected or different:
        problems = [f"missing {missing}"] * bool(missing) + [f"unexpected {unexpected}"] * bool(unexpected)
        problems += [f"size mismatch for {item}" for item in different[:5]]
        raise ValueError(
            f"{os.fspath(path)}: the weights do not fit {what} (checked before building the network): {'; '.join(problems)}"
        )
