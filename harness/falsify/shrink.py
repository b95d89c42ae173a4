"""Shrinking a counterexample towards the nominal, the way hypothesis shrinks a failing input: the fewest
parameters moved, each by the least, while the sample still fails.

1. The nominal itself is tried first: if it fails, nothing needs to move.
2. Fewest moved: each moved parameter, the one moved furthest first, is put back to its nominal value; the
   change is kept when the sample still fails.
3. Least movement: each parameter still moved (a box) is bisected between its nominal and its value, to the
   smallest displacement that still fails, within :data:`TOLERANCE` of its box (with ``parallel`` > 1,
   that many points of the interval are flown at once).

Only failing samples are ever accepted, so the shrunk case fails by construction (on the same or another
criterion: the report says which). Every try is a simulation, counted against the shrink budget.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from harness.falsify.objective import Robustness
from harness.falsify.space import SearchSpace

__all__ = ["TOLERANCE", "shrink"]

#: bisection stops when the interval left is this fraction of the variable's box
TOLERANCE = 0.01

Fly = Callable[[Sequence[dict[str, Any]]], Sequence[Robustness]]


def shrink(space: SearchSpace, values: dict[str, Any], fly: Fly, budget: int,
           parallel: int = 1) -> tuple[dict[str, Any], Robustness | None, int]:
    """(shrunk values, their robustness or None when nothing was accepted, simulations flown).
    ``fly(points)`` flies candidate points and returns their robustness, in order."""
    used = 0
    best: Robustness | None = None
    current = dict(values)

    def tries(points: list[dict[str, Any]]) -> list[Robustness]:
        nonlocal used
        points = points[:max(0, budget - used)]
        if not points:
            return []
        used += len(points)
        return list(fly(points))

    got = tries([space.nominal()])
    if got and got[0].falsified:
        return space.nominal(), got[0], used
    moved = sorted((v for v in space.variables if v.moved(current[v.path]) > 0),
                   key=lambda v: -v.moved(current[v.path]))
    for v in moved:  # fewest moved
        trial = {**current, v.path: v.nominal}
        got = tries([trial])
        if not got:
            return current, best, used
        if got[0].falsified:
            current, best = trial, got[0]
    for v in space.variables:  # least movement
        if v.kind != "box" or v.moved(current[v.path]) == 0:
            continue
        far, lo, hi = float(current[v.path]), 0.0, 1.0  # fraction of the way from the nominal to `far`
        span = abs(far - float(v.nominal)) / (v.high - v.low)
        while (hi - lo) * span > TOLERANCE and used < budget:
            k = max(1, parallel)
            fractions = [lo + (hi - lo) * (i + 1) / (k + 1) for i in range(k)]
            points = [{**current, v.path: float(v.nominal) + f * (far - float(v.nominal))} for f in fractions]
            got = tries(points)
            if not got:
                break
            failing = [i for i, r in enumerate(got) if r.falsified]
            if failing:
                i = failing[0]
                hi, best = fractions[i], got[i]
                lo = fractions[i - 1] if i > 0 else lo
            else:
                lo = fractions[len(got) - 1]
        current = {**current, v.path: float(v.nominal) + hi * (far - float(v.nominal))}
    return current, best, used
