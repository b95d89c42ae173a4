"""The one decorator of the compiled core: numba ``@njit(cache=True)``.

Every equation kernel (plain functions over floats, tuples and numpy arrays) is
decorated with :func:`kernel`; the same function runs compiled or, with
``NUMBA_DISABLE_JIT=1``, as plain Python for debugging. ``error_model='numpy'``:
a division by zero gives inf/nan (caught by the envelope check as a non-finite
state) instead of raising inside compiled code.

The on-disk cache lives in ``$NUMBA_CACHE_DIR`` (default ``~/.cache/snac-ndi-harness/numba``)
under the hash of every file of the core (:data:`CORE_FILES`): numba checks only the file
that defines a function, so a kernel inlined from another file would otherwise stay stale in
its callers' cache after that file changed.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba import njit, prange  # noqa: F401  (prange re-exported for the batch loop)

_ROOT = Path(__file__).resolve().parent.parent
#: the files holding kernels or calling them from compiled code
CORE_FILES = ("aircraft_models/jit.py", "aircraft_models/affine.py", "aircraft_models/longitudinal.py",
              "aircraft_models/actuators.py", "aircraft_models/normalisation.py", "aircraft_models/analytic.py",
              "aircraft_models/plant.py",
              "controllers/ndi.py", "controllers/snac.py", "controllers/snac_ndi.py", "controllers/bias_corrector.py",
              "harness/cost.py", "harness/fastloop.py")


def _cache_dir() -> str:
    h = hashlib.sha256(numba.__version__.encode())
    for rel in CORE_FILES:
        p = _ROOT / rel
        h.update(rel.encode() + b"\0" + (p.read_bytes() if p.exists() else b"") + b"\0")
    base = os.environ.get("NUMBA_CACHE_DIR") or str(Path.home() / ".cache" / "snac-ndi-harness" / "numba")
    return str(Path(base) / h.hexdigest()[:16])


numba.config.CACHE_DIR = _cache_dir()  # type: ignore[attr-defined]


def kernel(fn):
    """Compile ``fn`` lazily on first call, cached on disk (see the module docstring)."""
    return njit(cache=True, error_model="numpy")(fn)


def parallel_kernel(fn):
    """:func:`kernel` with ``parallel=True``: ``prange`` loops run over the cores."""
    return njit(cache=True, error_model="numpy", parallel=True)(fn)
