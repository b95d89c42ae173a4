"""SIGINT and SIGTERM end the command line cleanly: exit 130/143, one line, no traceback.

Both signals raise :class:`Interrupted` (a ``BaseException``, so no ``except Exception``
swallows it), which unwinds through every ``finally``: staged results are removed
(:mod:`harness.report.output`), JSBSim sandboxes closed. A repeated signal during that
unwinding is ignored, so the clean-up finishes. Standard library only: installed
before anything heavy is imported.
"""
from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["Interrupted", "message", "signals_raise"]


class Interrupted(BaseException):
    """The process received SIGINT or SIGTERM."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)

    @property
    def exit_code(self) -> int:
        """The shell's exit code for the signal: 128 + its number (130 SIGINT, 143 SIGTERM)."""
        return 128 + self.signum


def _in_jit(frame) -> bool:
    """Whether the handler runs inside numba's compiler or llvmlite (a ctypes callback of LLVM)."""
    while frame is not None:
        name = frame.f_code.co_filename
        if "/numba/" in name or "/llvmlite/" in name:
            return True
        frame = frame.f_back
    return False


def _raise(signum: int, frame) -> None:
    if _in_jit(frame):
        # an exception raised there is lost, or crashes the process: ask again in 50 ms
        threading.Timer(0.05, os.kill, (os.getpid(), signum)).start()
        return
    for s in (signal.SIGINT, signal.SIGTERM):  # the first signal wins; clean-up is not interrupted again
        signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)


@contextmanager
def signals_raise() -> Iterator[None]:
    """Within the block SIGINT/SIGTERM raise :class:`Interrupted`; the old handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def message(exc: BaseException) -> tuple[str, int]:
    """The one line and the exit code for an interruption (``Interrupted`` or ``KeyboardInterrupt``)."""
    name, code = (signal.Signals(exc.signum).name, exc.exit_code) if isinstance(exc, Interrupted) else ("SIGINT", 130)
    return (f"harness: interrupted by {name}; no partial result was left (a result replaces the earlier "
            "one only when complete)"), code
