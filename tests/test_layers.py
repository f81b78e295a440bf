"""The package's rooms import only rooms beneath them, at module level and inside functions alike."""

import ast
from pathlib import Path

import pytest

import sb3_jsrl

PACKAGE = Path(sb3_jsrl.__file__).parent
# Bottom to top; a room may import itself and any room with a lower rank.
RANKS = {
    "common": 0,
    "envs": 1,
    "schedules": 1,
    "data": 2,
    "bc": 3,
    "iql": 4,
    "qtopt": 4,
    "guides": 5,
    "registration": 6,
    "zoo": 7,
    "sweep": 7,
    "cli": 8,
    "__init__": 9,
}


def room_of(module: str) -> str:
    """``sb3_jsrl.data.offline`` -> ``data``; the package itself (``sb3_jsrl``) is its facade, ``__init__``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def package_of(path: Path) -> str:
    module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return module.removesuffix(".__init__") if path.name == "__init__.py" else module.rpartition(".")[0]


def imported_modules(source: str, package: str) -> list[tuple[int, str]]:
    """:return: (line, module) of every import of a package module in ``source``, relative imports resolved"""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                found.append((node.lineno, f"{base}.{node.module}" if node.module else base))
            elif node.module:
                found.append((node.lineno, node.module))
    return [(line, module) for line, module in found if module == "sb3_jsrl" or module.startswith("sb3_jsrl.")]


MODULES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=[str(path.relative_to(PACKAGE)) for path in MODULES])
def test_every_import_goes_down_or_sideways(path):
    relative = path.relative_to(PACKAGE)
    room = relative.parts[0].removesuffix(".py") if len(relative.parts) > 1 or relative.name != "__init__.py" else "__init__"
    assert room in RANKS, f"{relative} is in no room of the layering; add it to RANKS"
    upward = [
        f"line {line}: {module}"
        for line, module in imported_modules(path.read_text(), package_of(path))
        if RANKS[room_of(module)] > RANKS[room]
    ]
    assert upward == [], f"{relative} ({room}) imports rooms above it: {upward}"


def test_the_layer_check_sees_function_level_and_relative_imports():
    source = "import numpy\ndef f():\n    from sb3_jsrl.bc import BCGuide\n    from ..data import offline\n"
    assert [module for _, module in imported_modules(source, "sb3_jsrl.common")] == ["sb3_jsrl.bc", "sb3_jsrl.data"]
