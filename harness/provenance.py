"""What a result was made with: library versions and the project's git commit, recorded with every result."""
from __future__ import annotations

import platform
import subprocess
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path

__all__ = ["versions", "versions_once"]

#: this thread's :func:`versions` while :func:`versions_once` holds it (``memo``: [] until made)
_HELD = threading.local()


@contextmanager
def versions_once() -> Iterator[None]:
    """Within it, :func:`versions` is made once: a result's summary and its manifest record the same, and the
    git subprocesses (about 60 ms of wall clock) run once."""
    if getattr(_HELD, "memo", None) is not None:
        yield
        return
    _HELD.memo = []
    try:
        yield
    finally:
        _HELD.memo = None


def versions() -> dict[str, object]:
    """Library versions and the project's git commit, recorded with every result.

    Returns
    -------
    dict
        ``python`` and each installed library's version; ``git_commit`` and ``git_dirty`` (uncommitted
        changes to tracked files) when the package runs from a git checkout.
    """
    memo = getattr(_HELD, "memo", None)
    if memo is None:
        return _versions()
    if not memo:
        memo.append(_versions())
    return dict(memo[0])


def _versions() -> dict[str, object]:
    out: dict[str, object] = {"python": platform.python_version()}
    for pkg in ("snac-ndi-harness", "numpy", "scipy", "pandas", "torch", "jsbsim", "pydantic"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                                text=True, timeout=5)
        if commit.returncode == 0:
            out["git_commit"] = commit.stdout.strip()
            # uncommitted changes to tracked files: the commit alone does not say what ran
            status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                    cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5)
            if status.returncode == 0:
                out["git_dirty"] = bool(status.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return out
