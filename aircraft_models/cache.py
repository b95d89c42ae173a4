"""The user cache: results that depend only on installed inputs and the code computing them, kept on disk.

Root: ``$HARNESS_CACHE_DIR`` or ``~/.cache/snac-ndi-harness`` (the trained critics' root too,
:func:`controllers.snac.cache_dir`). Each entry is one JSON file named by the SHA-256 of its key, which a
caller builds from everything the value depends on (library versions, input files' content, the computing
modules' source: :func:`source_hash`). An entry is written atomically (a temporary file in the same folder,
then renamed); one that does not read or parse, or whose stored key differs, is treated as missing and
rewritten. Nothing here deletes a file: an outdated entry is simply never looked up again.

JSON keeps floats exactly (``repr`` round trip), so a value read back equals the value computed.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

__all__ = ["CACHE_ENV", "cached_json", "files_hash", "source_hash", "user_cache_root"]

CACHE_ENV = "HARNESS_CACHE_DIR"
#: set to 1 to bypass the on-disk cache (read nothing, write nothing)
DISABLE_ENV = "HARNESS_NO_DISK_CACHE"
_ROOT = Path(__file__).resolve().parent.parent


def user_cache_root() -> Path:
    """``$HARNESS_CACHE_DIR``, else ``~/.cache/snac-ndi-harness``."""
    root = os.environ.get(CACHE_ENV)
    return Path(root) if root else Path.home() / ".cache" / "snac-ndi-harness"


def files_hash(paths: Iterable[Path]) -> str:
    """SHA-256 over every file under ``paths`` (files or folders, walked in sorted order): names and content."""
    h = hashlib.sha256()
    for top in paths:
        top = Path(top)
        found = [top] if top.is_file() else sorted(p for p in top.rglob("*") if p.is_file())
        for p in found:
            h.update(str(p.relative_to(top.parent)).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


_SOURCE_HASHES: dict[tuple[str, ...], str] = {}


def source_hash(*rel_paths: str) -> str:
    """SHA-256 of the project's source files or folders ``rel_paths`` (relative to the project root), kept per
    process: a cache key's part for the code that computes the value."""
    if rel_paths not in _SOURCE_HASHES:
        _SOURCE_HASHES[rel_paths] = files_hash(
            sorted(p for rel in rel_paths for p in ((_ROOT / rel).rglob("*.py") if (_ROOT / rel).is_dir()
                                                    else [_ROOT / rel])))
    return _SOURCE_HASHES[rel_paths]


def _read(path: Path, key: dict[str, Any]) -> Any:
    try:
        entry = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(entry, dict) or entry.get("key") != key or "value" not in entry:
        return None
    return entry["value"]


def _write(path: Path, key: dict[str, Any], value: Any) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    except OSError:
        return  # an unwritable cache: the value is still returned, just not kept
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump({"key": key, "value": value}, f)
        os.replace(tmp, path)
    except (OSError, TypeError, ValueError):
        try:
            os.unlink(tmp)  # our own temporary file only
        except OSError:
            pass


def cached_json(kind: str, key: dict[str, Any], compute: Callable[[], Any]) -> Any:
    """The value stored under ``key`` in ``<root>/<kind>/``, else ``compute()`` (a JSON-able value of lists,
    dicts, strings and floats), stored and returned. ``key`` must be JSON-able and name everything the value
    depends on."""
    if os.environ.get(DISABLE_ENV) == "1":
        return compute()
    key = json.loads(json.dumps(key, sort_keys=True))  # as it reads back (tuples as lists)
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:32]
    path = user_cache_root() / kind / f"{digest}.json"
    value = _read(path, key)
    if value is None:
        value = compute()
        _write(path, key, value)
        value = json.loads(json.dumps(value))  # the same form a warm run reads
    return value
