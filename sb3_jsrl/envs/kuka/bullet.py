"""PyBullet, imported and connected without the lines it prints: its build banner and the ``argv[0]=`` line."""

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from typing import Any

# pybullet writes with C stdio, below Python's sys.stdout / sys.stderr: only the file descriptors can be silenced.
_STDOUT, _STDERR = 1, 2


def _flush_c_stdio() -> None:
    # C stdout is fully buffered when it is a pipe: what pybullet printed must leave before the descriptor is restored.
    with contextlib.suppress(OSError, AttributeError, TypeError):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def quiet_stdio() -> Iterator[None]:
    """
    Send what C code writes to the process's stdout and stderr to ``os.devnull`` for the duration of the block.
    Anything another thread writes to them meanwhile is lost too, so keep the block short. Where the descriptors
    cannot be duplicated (no stdout, an unusual platform), the block runs unsilenced.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved: list[int] = []
    try:
        for descriptor in (_STDOUT, _STDERR):
            saved.append(os.dup(descriptor))
    except OSError:
        for descriptor in saved:
            os.close(descriptor)
        saved = []
    if not saved:
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, _STDOUT)
        os.dup2(devnull, _STDERR)
        yield
    finally:
        _flush_c_stdio()
        os.dup2(saved[0], _STDOUT)
        os.dup2(saved[1], _STDERR)
        for descriptor in (*saved, devnull):
            os.close(descriptor)


# The build banner goes to stderr when the extension module is first imported.
with quiet_stdio():
    import pybullet
from pybullet_utils.bullet_client import BulletClient  # noqa: E402  (after pybullet's quiet first import)


class _Client(BulletClient):
    """A ``BulletClient`` that binds each pybullet function to its client id once, not at every call."""

    def __getattr__(self, name: str) -> Any:
        # BulletClient builds a functools.partial (and asks inspect whether it should) at every attribute lookup:
        # ~30 us, ~40 lookups per env step. Stored on the instance, the next lookup does not reach __getattr__.
        attribute = super().__getattr__(name)
        if name != "disconnect":  # BulletClient marks the client closed when disconnect is looked up
            self.__dict__[name] = attribute
        return attribute


def connect() -> BulletClient:
    """:return: a new ``DIRECT`` client (headless, private to the caller), without the ``argv[0]=`` line it prints"""
    with quiet_stdio():
        return _Client(connection_mode=pybullet.DIRECT)


__all__ = ["BulletClient", "connect", "pybullet", "quiet_stdio"]
