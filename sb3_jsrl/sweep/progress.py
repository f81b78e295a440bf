"""One updating progress line: trials finished / running / pending / failed, elapsed time and an estimate of the rest."""

import sys
import time
from typing import TextIO


def _clock(elapsed: float) -> str:
    seconds = round(elapsed)
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    """
    :param name: the sweep's name, printed first
    :param total: trials to run in this invocation (finished ones already skipped)
    :param quiet: print nothing
    :param stream: where to print (default: stderr); a terminal gets one line rewritten in place, anything else a new
        line whenever the counts change
    """

    def __init__(self, name: str, total: int, quiet: bool = False, stream: TextIO | None = None) -> None:
        self.name = name
        self.total = total
        self.quiet = quiet
        self.stream = sys.stderr if stream is None else stream
        self.start = time.monotonic()
        #: when the first trial was dispatched (``None``: at ``start``); the estimate is made from the trials' time
        self.trials_start: float | None = None
        self._last = ""
        self._in_place = self.stream.isatty()

    def line(self, finished: int, running: int, pending: int, failed: int) -> str:
        """:return: the progress line for these counts"""
        now = time.monotonic()
        elapsed = now - self.start
        done = finished + failed
        if done > 0 and done < self.total:
            rest = f"~{_clock((now - (self.trials_start or self.start)) / done * (self.total - done))} left"
        elif done >= self.total:
            rest = "done"
        else:
            rest = "estimating"
        return (
            f"[{self.name}] {finished}/{self.total} finished, {running} running, {pending} pending, {failed} failed"
            f" | {_clock(elapsed)} elapsed, {rest}"
        )

    def update(self, finished: int, running: int, pending: int, failed: int) -> None:
        """Show the current counts."""
        if self.quiet:
            return
        text = self.line(finished, running, pending, failed)
        if self._in_place:
            self.stream.write("\r" + text.ljust(len(self._last)))
            self.stream.flush()
        elif text.split(" | ")[0] != self._last.split(" | ")[0]:
            self.stream.write(text + "\n")
            self.stream.flush()
        self._last = text

    def close(self) -> None:
        """End the updating line."""
        if not self.quiet and self._in_place and self._last:
            self.stream.write("\n")
            self.stream.flush()

    def say(self, message: str) -> None:
        """Print a message on its own line (unless quiet)."""
        if self.quiet:
            return
        if self._in_place and self._last:
            self.stream.write("\n")
            self._last = ""
        self.stream.write(message + "\n")
        self.stream.flush()
