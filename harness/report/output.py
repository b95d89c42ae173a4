"""Result directories and files the harness owns: checked before a run, replaced atomically.

A result directory carries a manifest (``.harness-manifest.json``: the tool, the
command and every file it wrote). The tool replaces or deletes only a directory
it recognises by that manifest, and only if every file in it is one the manifest
lists: a user's file, a non-empty directory without a manifest, or a file at the
path is refused (:class:`OutputError`, one line, exit 2) before anything is flown.

Life of a result (:class:`StagedOutput`):

1. ``open``: check the target, take an exclusive lock (``flock`` on a file named by
   the path's hash in a private folder of the temp dir: a second run on the same path
   is refused at once, the first one finishes), repair what a killed run left (below),
   and create the staging directory ``.NAME.harness-new-XXXX`` beside it, which
   also proves the location is creatable and writable.
2. The caller writes into ``staged.path``.
3. ``commit``: write the manifest, then swap the staging directory in. On Linux
   the swap is one ``renameat2(RENAME_EXCHANGE)``: the path holds the complete old
   or the complete new result at every instant. Elsewhere it is two renames (old
   aside to ``.NAME.harness-old``, new in) with SIGINT/SIGTERM blocked between
   them; a SIGKILL there leaves the old result complete in ``.NAME.harness-old``,
   and the next run on the path puts it back before doing anything else.
4. Any error or signal before the swap removes the staging directory; the old
   result is untouched. Staging directories left by a killed run are removed by
   the next run on the same path (recognised by their name *and* a marker or
   manifest inside, so nothing else is ever removed).

Lock files stay (removing one would race with a waiting run); they are empty and
outside the user's folders.
"""
from __future__ import annotations

import ctypes
import errno
import fcntl
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["MANIFEST", "OutputBusyError", "OutputError", "SIBLING_EXTRA", "STAGING_MARK", "STALE_FILE_AGE_S",
           "StagedOutput", "TOOL", "WRITE_FAILURES", "atomic_dir", "check_replaceable", "discard_pending",
           "foreign_entries", "read_manifest", "strict_json", "write_atomic"]

MANIFEST = ".harness-manifest.json"
STAGING_MARK = ".harness-staging"
TOOL = "snac-ndi-harness"
#: staging and aside files older than this, of a path not locked, are a killed run's (single files only)
STALE_FILE_AGE_S = 3600.0

#: staged outputs not yet committed; the CLI discards them on any exit
_PENDING: set["StagedOutput"] = set()


#: errors of a write that the user's system, not the harness, must fix: full disk or quota, file too large,
#: read-only or failing file system. Raised while a result is written, they are one line (OutputError).
WRITE_FAILURES = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO})


class OutputError(Exception):
    """An output location the harness must not or cannot write; one line, exit code 2."""


class OutputBusyError(OutputError):
    """Another harness process is writing the same output location."""


# -- strict JSON ---------------------------------------------------------------------------------

def _finite(obj: Any, where: str, nulled: dict[str, str]) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        nulled[where or "(top level)"] = repr(obj)
        return None
    if isinstance(obj, dict):
        return {k: _finite(v, f"{where}.{k}" if where else str(k), nulled) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v, f"{where}[{i}]", nulled) for i, v in enumerate(obj)]
    return obj


def strict_json(obj: Any, indent: int | None = 2) -> str:
    """``obj`` as strict JSON (RFC 8259: no NaN or Infinity tokens), ending in a newline.

    A non-finite float becomes ``null``; if ``obj`` is a mapping, the key
    ``non_finite`` then lists each such field (dotted path) with its value and why
    it is null, so a reader can tell a missing number from a failed computation.
    """
    nulled: dict[str, str] = {}
    clean = _finite(obj, "", nulled)
    if nulled and isinstance(clean, dict):
        clean["non_finite"] = {
            "reason": "JSON has no NaN or Infinity: these fields are written as null (for a run that "
                      "failed or diverged, its status and reason say why)",
            "fields": nulled}
    return json.dumps(clean, indent=indent, allow_nan=False) + "\n"


# -- single files ------------------------------------------------------------------------------

def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary sibling file, fsync and one rename.

    Readers see the old file or the new one, never part of one. Temporary files a
    killed writer left for this path (older than an hour) are removed.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale_files(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.harness-", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write here: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; an artifact is meant to be shared
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.errno not in WRITE_FAILURES:
            raise
        kept = "the previous file is unchanged" if path.exists() else "nothing was written"
        raise OutputError(f"{_short(path)}: cannot write: {exc.strerror or exc}; {kept}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _remove_stale_files(path: Path) -> None:
    now = time.time()
    for p in path.parent.glob(f".{path.name}.harness-*.tmp"):
        try:
            if p.is_file() and now - p.stat().st_mtime > STALE_FILE_AGE_S:
                p.unlink()
        except OSError:
            pass


# -- result directories ------------------------------------------------------------------------------

def _sibling(out: Path, tag: str) -> Path:
    return out.parent / f".{out.name}.harness-{tag}"


def read_manifest(d: Path) -> dict | None:
    """The manifest of directory ``d`` if it is one this tool wrote, else None."""
    try:
        doc = json.loads((d / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("tool") != TOOL or not isinstance(doc.get("files"), list):
        return None
    return doc


def _files_under(d: Path) -> list[str]:
    out = []
    for root, dirs, files in os.walk(d):
        dirs.sort()
        for f in sorted(files):
            out.append(os.path.relpath(os.path.join(root, f), d).replace(os.sep, "/"))
    return out


def foreign_entries(d: Path) -> list[str]:
    """Files in ``d`` that its manifest does not list (all of them if it has none)."""
    doc = read_manifest(d)
    listed = set(doc["files"]) if doc else set()
    return [f for f in _files_under(d) if f != MANIFEST and f not in listed]


def check_replaceable(out: Path) -> None:
    """Refuse (:class:`OutputError`) a path the tool may not replace with a result directory; a path the
    system cannot even look at (a name too long, a loop of links) is refused the same way."""
    try:
        _check_replaceable(out)
    except OSError as exc:
        raise OutputError(f"{_short(out)}: not a usable results directory: {exc.strerror or exc}") from None


def _short(p: Path) -> str:
    """``p`` for a message: a path of hundreds of characters is cut in the middle."""
    s = str(p)
    return s if len(s) <= 160 else f"{s[:80]}...{s[-60:]}"


def _check_replaceable(out: Path) -> None:
    if out.is_symlink():
        raise OutputError(f"{out}: is a symbolic link; the harness replaces only result directories it wrote "
                          "(choose another --out)")
    if not out.exists():
        return
    if not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory; the harness will not replace it "
                          "(choose another --out)")
    if not any(out.iterdir()):
        return
    if read_manifest(out) is None:
        raise OutputError(f"{out}: is a non-empty directory the harness did not write (no {MANIFEST}); "
                          "it will not replace it (choose another --out, or empty it)")
    foreign = foreign_entries(out)
    if foreign:
        more = f" (and {len(foreign) - 1} more)" if len(foreign) > 1 else ""
        raise OutputError(f"{out}: holds {foreign[0]!r}{more}, which the harness did not write; it will not "
                          "replace the directory (move the file, or choose another --out)")


def _is_staging(p: Path) -> bool:
    return p.is_dir() and not p.is_symlink() and ((p / STAGING_MARK).exists() or read_manifest(p) is not None)


def _recover(out: Path) -> None:
    """Under the lock: put back a result a killed swap left aside; remove a killed run's staging."""
    old = _sibling(out, "old")
    if _is_staging(old):
        if not out.exists() and not out.is_symlink():
            os.rename(old, out)  # killed between the two renames: the old result is complete
        else:
            shutil.rmtree(old, ignore_errors=True)  # killed after the swap: the new one is in place
    for p in out.parent.glob(f".{out.name}.harness-new-*"):
        if _is_staging(p):
            shutil.rmtree(p, ignore_errors=True)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _rename(a: Path, b: Path) -> None:
    os.rename(a, b)


@contextmanager
def _signals_blocked() -> Iterator[None]:
    sigs = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _swap_in(staging: Path, out: Path) -> None:
    """Put ``staging`` at ``out`` (the caller blocks SIGINT/SIGTERM around it)."""
    if not out.exists():
        _rename(staging, out)
    elif _exchange(staging, out):
        shutil.rmtree(staging, ignore_errors=True)  # now the old result
    else:
        old = _sibling(out, "old")
        _rename(out, old)
        _rename(staging, out)  # a SIGKILL before this line: the next run renames old back
        shutil.rmtree(old, ignore_errors=True)


def _why(exc: OSError) -> str:
    if isinstance(exc, (FileExistsError, NotADirectoryError)) and exc.filename:
        return f"{exc.filename} is a file, not a directory"
    return f"{exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else "")


#: what the staging and aside names add to a result's name (``.NAME.harness-new-XXXXXXXX``)
SIBLING_EXTRA = len(".") + len(".harness-new-") + 8


def _check_name_length(out: Path) -> None:
    """Refuse a results path the file system cannot hold (each name at most NAME_MAX, usually 255 bytes; the
    results directory's own name with room for the staging suffix; the whole within PATH_MAX): one line,
    before any folder is created."""
    existing = out.parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    try:
        name_max, path_max = os.pathconf(existing, "PC_NAME_MAX"), os.pathconf(existing, "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    for part in out.relative_to(existing).parts[:-1]:
        if len(os.fsencode(part)) > name_max:
            raise OutputError(f"{_short(out)}: a folder name is too long ({len(os.fsencode(part))} bytes, at most "
                              f"{name_max} here; choose a shorter --out)")
    n = len(os.fsencode(out.name))
    if n + SIBLING_EXTRA > name_max:
        raise OutputError(f"{_short(out)}: the name is too long ({n} bytes; a results directory's name may have "
                          f"at most {name_max - SIBLING_EXTRA} here, choose a shorter --out)")
    if len(os.fsencode(out)) + SIBLING_EXTRA >= path_max:
        raise OutputError(f"{_short(out)}: the path is too long for this system (choose a shorter --out)")


def _lock_path(out: Path) -> Path:
    """The lock of ``out``: in a private directory of the temp dir, named by the real path's hash, so
    that no lock file lands in the user's folders and two spellings of one path share a lock."""
    import hashlib

    real = os.path.join(os.path.realpath(out.parent), out.name)
    d = Path(tempfile.gettempdir()) / f"snac-ndi-harness-locks-{os.getuid()}"
    d.mkdir(mode=0o700, exist_ok=True)
    return d / (hashlib.sha256(os.fsencode(real)).hexdigest()[:32] + ".lock")


class StagedOutput:
    """A result directory being written: see the module docstring. ``path`` is where to write."""

    def __init__(self, out: Path | str, command: list[str] | None = None) -> None:
        raw = Path(out)
        self.out = Path(os.path.abspath(raw))
        self.command = ["harness", *sys.argv[1:]] if command is None else list(command)
        if not self.out.name or self.out.name in (".", "..") or self.out == self.out.parent:
            raise OutputError(f"{raw}: not a usable results directory")
        _check_name_length(self.out)  # before a folder is created: the staging and aside names must fit too
        cwd = Path.cwd()
        if cwd == self.out or self.out in cwd.parents:
            raise OutputError(f"{raw}: is the current directory or contains it; the harness will not replace it")
        self._lock_fd: int | None = None
        self.path: Path | None = None
        parent = self.out.parent
        check_replaceable(self.out)  # before anything is created, so a refusal leaves no trace
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self._lock_fd = os.open(_lock_path(self.out), os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(f"{raw}: cannot create the results directory here: {_why(exc)}") from None
        try:
            try:
                fcntl.flock(self._lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise OutputBusyError(f"{raw}: another harness process is writing this results directory; "
                                      "nothing was flown (wait for it, or choose another --out)") from None
            try:
                _recover(self.out)
                check_replaceable(self.out)
                self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.harness-new-", dir=parent))
                (self.path / STAGING_MARK).touch()
                self.path.chmod(0o755)  # mkdtemp's 0700 would survive the rename
            except OSError as exc:
                raise OutputError(f"{_short(raw)}: cannot write the results directory here: {_why(exc)}") from None
        except BaseException:
            self.discard()
            raise
        _PENDING.add(self)

    def commit(self) -> Path:
        """Write the manifest and put the new result in place of the old; returns the path."""
        if self.path is None:
            raise RuntimeError("commit of a discarded output")
        files = [f for f in _files_under(self.path) if f not in (STAGING_MARK, MANIFEST)]
        from harness.provenance import versions

        manifest = {"tool": TOOL, "command": self.command, "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                                     time.gmtime()),
                    "versions": versions(), "files": files}
        (self.path / MANIFEST).write_text(strict_json(manifest), encoding="utf-8")
        (self.path / STAGING_MARK).unlink()  # the manifest now marks it as ours
        with _signals_blocked():  # a signal is delivered after this block, with the swap complete
            _swap_in(self.path, self.out)
            self.path = None
        self._release()
        return self.out

    def discard(self) -> None:
        """Remove the staging directory (the old result stays) and release the lock."""
        if self.path is not None:
            shutil.rmtree(self.path, ignore_errors=True)
            self.path = None
        self._release()

    def _release(self) -> None:
        _PENDING.discard(self)
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing releases the flock
            self._lock_fd = None


def discard_pending() -> None:
    """Discard every staged output not committed (the CLI calls this on its way out)."""
    with _signals_blocked():  # a signal now would leave the staging directory half removed
        for s in list(_PENDING):
            s.discard()


@contextmanager
def atomic_dir(out_dir: Path | str | StagedOutput, command: list[str] | None = None) -> Iterator[Path]:
    """Yield a staging directory; on success it replaces ``out_dir`` (see :class:`StagedOutput`),
    on any error or signal it is removed and ``out_dir`` is left as it was."""
    staged = out_dir if isinstance(out_dir, StagedOutput) else StagedOutput(out_dir, command)
    try:
        yield staged.path
        staged.commit()
    except OSError as exc:
        if exc.errno not in WRITE_FAILURES:
            raise
        kept = "the previous result is unchanged" if staged.out.exists() else "nothing was written"
        raise OutputError(f"{_short(staged.out)}: cannot write the result: {exc.strerror or exc}"
                          f"{f' ({exc.filename})' if exc.filename else ''}; {kept}") from None
    finally:
        staged.discard()
