"""Checks of the arguments users give: each returns the value in its plain Python type or raises an error that names
the argument, what it got and what was expected (nothing is silently coerced)."""

import math
from collections.abc import Sequence

import numpy as np

# Horizons and step counts beyond this are no episode length: json keeps them exactly, numpy's int64 would overflow.
MAX_STEPS = 2**62


def is_whole_number(value: object) -> bool:
    """:return: whether ``value`` is a Python or numpy integer (``bool`` is not)"""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_number(value: object) -> bool:
    """:return: whether ``value`` is a Python or numpy real number (``bool`` is not)"""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def check_count(value: object, name: str, unit: str, minimum: int = 1) -> int:
    """
    :param value: a count given by the user
    :param name: its name, for the message
    :param unit: what it counts (``"episodes"``, ``"environment steps"``, ...), for the message
    :param minimum: the smallest allowed value
    :return: the count as an int
    :raises ValueError: unless it is a whole number (a Python or numpy integer) of at least ``minimum``
    """
    if not is_whole_number(value) or not minimum <= value <= MAX_STEPS:  # type: ignore[operator]
        least = "a positive" if minimum == 1 else f"a whole number >= {minimum} of" if minimum else "a non-negative"
        raise ValueError(f"{name} must be {least} whole number of {unit}, got {value!r}")
    return int(value)  # type: ignore[call-overload]


def check_horizon(horizon: object, name: str) -> int:
    """
    :param horizon: a guide horizon given by the user
    :param name: its name, for the message
    :return: the horizon as an int
    :raises ValueError: unless it is a non-negative whole number of steps (a Python or numpy integer)
    """
    return check_count(horizon, name, "steps", minimum=0)


def check_horizons(horizons: object, name: str = "horizons") -> list[int]:
    """
    :param horizons: guide horizons given by the user, one per stage
    :param name: their name, for the message
    :return: the same horizons as a list of ints
    """
    if isinstance(horizons, (str, bytes)) or not isinstance(horizons, Sequence | np.ndarray):
        raise ValueError(f"{name} must be a sequence of whole numbers of steps, got {horizons!r}")
    if len(horizons) == 0:
        raise ValueError(f"{name} must name at least one stage, got an empty sequence")
    if any(not is_whole_number(h) or not 0 <= h <= MAX_STEPS for h in horizons):
        raise ValueError(f"{name} must be non-negative whole numbers of steps (at most 2**62), got {list(horizons)}")
    return [int(h) for h in horizons]


def check_fraction(value: object, name: str) -> float:
    """
    :param value: a share given by the user, such as ``offline_fraction``
    :param name: its name, for the message
    :return: the share as a float
    :raises ValueError: unless it is a number strictly between 0 and 1
    """
    if not is_number(value) or not 0.0 < value < 1.0:  # type: ignore[operator]
        raise ValueError(f"{name} must be in (0, 1), got {value!r}")
    return float(value)  # type: ignore[arg-type]


def check_probability(value: object, name: str, upper_open: bool = False) -> float:
    """
    :param value: a probability given by the user
    :param name: its name, for the message
    :param upper_open: whether 1 itself is refused
    :return: the probability as a float
    :raises ValueError: unless it is a number in [0, 1] (or [0, 1))
    """
    if not is_number(value) or not (0.0 <= value < 1.0 if upper_open else 0.0 <= value <= 1.0):  # type: ignore[operator]
        raise ValueError(f"{name} must be a probability in [0, 1{')' if upper_open else ']'}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def check_finite(value: object, name: str) -> float:
    """
    :param value: a number given by the user or read from a file
    :param name: its name, for the message
    :return: the number as a float
    :raises ValueError: unless it is a finite number
    """
    if not is_number(value) or not math.isfinite(value):  # type: ignore[arg-type]
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def check_bool(value: object, name: str) -> bool:
    """
    :param value: a flag given by the user
    :param name: its name, for the message
    :return: the flag
    :raises TypeError: unless it is ``True`` or ``False``
    """
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return value
