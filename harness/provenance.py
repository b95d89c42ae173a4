"""What a result was made with: library versions and the project's git commit, recorded with every result."""
from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

__all__ = ["versions"]


def versions() -> dict[str, object]:
    """Library versions and the project's git commit, recorded with every result.

    Returns
    -------
    dict
        ``python`` and each installed library's version; ``git_commit`` and ``git_dirty`` (uncommitted
        changes to tracked files) when the package runs from a git checkout.
    """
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
