"""Package attributes imported when first used (PEP 562): a package's ``__init__`` stays cheap to import, so that
``sb3-jsrl --help`` and ``import sb3_jsrl`` need not import torch and SB3, while ``from package import Name`` works
as before."""

import sys
from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any


def lazy_attributes(package: str, sources: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """
    :param package: the package's ``__name__``
    :param sources: each lazily imported name and the module that defines it
    :return: the package's module-level ``__getattr__`` and ``__dir__``
    """

    def __getattr__(name: str) -> Any:
        if name not in sources:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(sources[name]), name)
        setattr(sys.modules[package], name, value)  # the next access finds it without this function
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *sources})

    return __getattr__, __dir__
