"""The test suite's wall time (issue 25, item 6): the fast subset (``pytest -m "not slow"``, target under 45 s)
and the whole suite (README's ``python -m pytest``, target under 3 minutes), on 2 idle cores. The nightly
tier (``pytest -m nightly``, the critic's retraining) is in neither: the nightly workflow runs it.

    python benchmarks/bench_suite.py [--cold] [--fast-only] [--write-bytecode] [-- PYTEST_ARGS...]

Each run is the README's command (pyproject's addopts add ``-n auto --dist loadgroup``) in a child process;
printed per run: its wall time beside the target, the CPU seconds of the whole process tree (user + system,
less sensitive to other load than the wall time) and the machine's load average before and after, which says
whether the figure is an idle one. Where the environment sets ``PYTHONDONTWRITEBYTECODE`` (this project's
development machine does), every process compiles the project's modules from source and pytest rewrites every
test module again (about 7 CPU s a pytest-xdist worker); the header says so, and ``--write-bytecode`` runs with
it unset, as a default Python does (the first such run writes the caches). ``--cold`` gives each run an empty
numba cache (``NUMBA_CACHE_DIR`` in a temporary folder), as a fresh clone whose core changed has; without it the
runs use the cache as it is.
The suite is run once (about 3 minutes, more on a loaded machine). Not collected by pytest.

The same 2-core machine has measured the same suite 1.7x apart on different days (a shared host), so each run
is also printed in units of a yardstick timed just before it (:func:`yardstick`: a fixed single-threaded
Python workload, best of three): the wall time over the yardstick's is comparable across days and machines
where the seconds are not.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _timing import best  # a sibling module: the scripts run as python benchmarks/X.py

ROOT = Path(__file__).resolve().parents[1]
#: (name, pytest arguments, target wall seconds); the whole suite's run also lists its 15 slowest tests (pytest's
#: --durations, which changes nothing else), the tests to look at when the figure grows
RUNS = (("fast subset", ["-m", "not slow"], 45.0), ("whole suite", ["--durations=15"], 180.0))


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _workload() -> int:
    acc = 0
    for i in range(3_000_000):
        acc += i * i % 7
    return acc


def yardstick() -> float:
    """Best of three wall seconds of a fixed single-threaded Python workload (0.31-0.39 s on the machine of the
    README's figures, 2026-12-22): the machine's speed, timed beside the suite."""
    return best(_workload, 3)


def run(name: str, args: list[str], target_s: float, cold: bool, extra: list[str], bytecode: bool) -> None:
    env = dict(os.environ)
    if bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    with tempfile.TemporaryDirectory(prefix="bench-suite-numba-") as cache:
        if cold:
            env["NUMBA_CACHE_DIR"] = cache
        load_before = os.getloadavg()[0]
        unit = yardstick()
        cpu0, t0 = _children_cpu_s(), time.perf_counter()
        # the children's output goes to this terminal: pytest's progress is the progress shown
        rc = subprocess.run([sys.executable, "-m", "pytest", *args, *extra], cwd=ROOT, env=env).returncode
        wall, cpu = time.perf_counter() - t0, _children_cpu_s() - cpu0
    verdict = "meets" if wall < target_s else "misses"
    print(f"{name}: {wall:.0f} s wall ({verdict} the target {target_s:.0f} s), {cpu:.0f} CPU s, exit {rc}, "
          f"load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after"
          f"{', numba cache empty at the start' if cold else ''}; yardstick {unit:.3f} s, the run "
          f"{wall / unit:.0f} yardsticks wall, {cpu / unit:.0f} CPU", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cold", action="store_true", help="start each run with an empty numba cache")
    ap.add_argument("--fast-only", action="store_true", help="time the fast subset only")
    ap.add_argument("--write-bytecode", action="store_true", help="run with PYTHONDONTWRITEBYTECODE unset")
    ap.add_argument("pytest_args", nargs="*", help="more pytest arguments, after --")
    a = ap.parse_args()
    no_pyc = bool(os.environ.get("PYTHONDONTWRITEBYTECODE")) and not a.write_bytecode
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.1f}; "
          + ("PYTHONDONTWRITEBYTECODE set: every import compiles from source (--write-bytecode: unset)" if no_pyc
             else "bytecode cached"), flush=True)
    for name, args, target in RUNS[:1] if a.fast_only else RUNS:
        run(name, args, target, a.cold, a.pytest_args, a.write_bytecode)


if __name__ == "__main__":
    main()
