"""Gymnasium spaces to and from plain JSON, so a guide file describes its spaces without pickle."""

from typing import Any

import numpy as np
from gymnasium import spaces

# JSON has no infinities: unbounded Box limits are written as these strings.
_NON_FINITE = {"inf": np.inf, "-inf": -np.inf}


def _bounds_to_json(values: np.ndarray) -> list[Any]:
    return [
        ("inf" if value > 0 else "-inf") if isinstance(value, float) and np.isinf(value) else value
        for value in values.reshape(-1).tolist()
    ]


def _bounds_from_json(values: list[Any], shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    decoded = [_NON_FINITE[value] if isinstance(value, str) else value for value in values]
    return np.array(decoded).reshape(shape).astype(dtype)


def space_to_json(space: spaces.Space) -> dict[str, Any]:
    """
    :param space: a Box, Discrete, MultiDiscrete, MultiBinary or Dict space (Dicts of these)
    :return: a JSON-safe description from which :func:`space_from_json` rebuilds an equal space
    :raises TypeError: for other spaces
    """
    if isinstance(space, spaces.Box):
        return {
            "type": "Box",
            "dtype": str(space.dtype),
            "shape": list(space.shape),
            "low": _bounds_to_json(space.low),
            "high": _bounds_to_json(space.high),
        }
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.MultiDiscrete):
        return {"type": "MultiDiscrete", "nvec": space.nvec.tolist(), "start": space.start.tolist(), "dtype": str(space.dtype)}
    if isinstance(space, spaces.MultiBinary):
        return {"type": "MultiBinary", "n": np.asarray(space.n).tolist()}
    if isinstance(space, spaces.Dict):
        return {"type": "Dict", "spaces": {key: space_to_json(subspace) for key, subspace in space.spaces.items()}}
    raise TypeError(f"Cannot describe the space {space} in JSON: expected Box, Discrete, MultiDiscrete, MultiBinary or Dict")


def space_from_json(description: dict[str, Any]) -> spaces.Space:
    """
    :param description: the output of :func:`space_to_json`
    :return: the space
    :raises ValueError: for an unknown space type
    """
    kind = description.get("type")
    if kind == "Box":
        dtype = np.dtype(description["dtype"])
        shape = tuple(description["shape"])
        return spaces.Box(
            low=_bounds_from_json(description["low"], shape, dtype),
            high=_bounds_from_json(description["high"], shape, dtype),
            shape=shape,
            dtype=dtype,  # type: ignore[arg-type]
        )
    if kind == "Discrete":
        return spaces.Discrete(description["n"], start=description["start"])
    if kind == "MultiDiscrete":
        return spaces.MultiDiscrete(description["nvec"], start=description["start"], dtype=description["dtype"])
    if kind == "MultiBinary":
        return spaces.MultiBinary(description["n"])
    if kind == "Dict":
        return spaces.Dict({key: space_from_json(subspace) for key, subspace in description["spaces"].items()})
    raise ValueError(f"Unknown space type {kind!r} in {description}")
