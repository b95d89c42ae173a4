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
import signal
import threading
from pathlib import Path

import numba
import numba.core.event
from numba import njit, prange  # noqa: F401  (prange re-exported for the batch loop)

__all__ = ["CORE_FILES", "kernel", "parallel_kernel"]

_ROOT = Path(__file__).resolve().parent.parent
#: the files holding kernels or calling them from compiled code
CORE_FILES = ("aircraft_models/jit.py", "aircraft_models/affine.py", "aircraft_models/longitudinal.py",
              "aircraft_models/actuators.py", "aircraft_models/normalisation.py", "aircraft_models/analytic.py",
              "aircraft_models/plant.py", "aircraft_models/wind.py", "harness/loop/sensors.py",
              "controllers/ndi.py", "controllers/snac.py", "controllers/snac_ndi.py", "controllers/bias_corrector.py",
              "controllers/compiled.py", "aircraft_models/jsbsim/elevator.py", "aircraft_models/jsbsim/lateral.py",
              "aircraft_models/jsbsim/thrust.py", "aircraft_models/jsbsim/compiled.py",
              "aircraft_models/jsbsim/native.py", "harness/judge/cost.py",
              "harness/loop/step.py", "harness/loop/fastloop.py", "harness/loop/jsbloop.py", "harness/judge/metrics.py")


def _cache_dir() -> str:
    h = hashlib.sha256(numba.__version__.encode())
    for rel in CORE_FILES:
        p = _ROOT / rel
        h.update(rel.encode() + b"\0" + (p.read_bytes() if p.exists() else b"") + b"\0")
    base = os.environ.get("NUMBA_CACHE_DIR") or str(Path.home() / ".cache" / "snac-ndi-harness" / "numba")
    return str(Path(base) / h.hexdigest()[:16])


numba.config.CACHE_DIR = _cache_dir()  # type: ignore[attr-defined]


class _SignalsHeldWhileCompiling(numba.core.event.Listener):
    """SIGINT/SIGTERM are held (blocked, not lost) while numba compiles: a Python signal handler run
    inside LLVM's callbacks loses its exception or crashes the process (seen: SIGSEGV on a signal
    during a cold-cache compile). The held signal is delivered the moment the compile ends."""

    _HELD = {signal.SIGINT, signal.SIGTERM}

    def __init__(self) -> None:
        self._depth = threading.local()

    def on_start(self, event) -> None:
        d = getattr(self._depth, "n", 0)
        if d == 0:
            signal.pthread_sigmask(signal.SIG_BLOCK, self._HELD)
        self._depth.n = d + 1

    def on_end(self, event) -> None:
        self._depth.n = getattr(self._depth, "n", 1) - 1
        if self._depth.n == 0:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, self._HELD)


_held = _SignalsHeldWhileCompiling()  # one depth count over both locks: they nest
for _kind in ("numba:compiler_lock", "numba:llvm_lock"):
    numba.core.event.register(_kind, _held)


def kernel(fn):
    """Compile ``fn`` lazily on first call, cached on disk (see the module docstring)."""
    return njit(cache=True, error_model="numpy")(fn)


def inline_kernel(fn):
    """:func:`kernel` inlined into its compiled callers (numba ``inline='always'``): for a step called once per
    loop iteration with many arrays, whose call would cost as much as its work."""
    return njit(cache=True, error_model="numpy", inline="always")(fn)


def parallel_kernel(fn):
    """:func:`kernel` with ``parallel=True``: ``prange`` loops run over the cores."""
    return njit(cache=True, error_model="numpy", parallel=True)(fn)
