"""What the benchmark scripts share (imported as a sibling module: they run as ``python benchmarks/X.py``)."""
from __future__ import annotations

import time
from collections.abc import Callable


def best(fn: Callable[[], object], repeat: int, clock: Callable[[], float] = time.perf_counter) -> float:
    """The shortest of ``repeat`` timings of ``fn()`` by ``clock`` (default the wall clock; ``time.thread_time``:
    this thread's CPU time, what a loaded machine's waits do not count), seconds: the least disturbed by other
    load."""
    times = []
    for _ in range(repeat):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return min(times)
