"""Closed-loop cost on the analytic plant: what a Monte Carlo campaign pays per run.

Prints, from one run of this script: bare plant steps per second, closed-loop NDI
steps per second (plant + controller + logging), their ratio, and the wall time of
one 45 s Table 3 run. Run: ``python benchmarks/bench_loop.py``.
"""
from __future__ import annotations

import time

from aircraft_models.aircraft import load_aircraft
from aircraft_models.analytic import AnalyticPlant
from controllers.base import Gains
from controllers.ndi import NDIController
from harness.loop.simulate import ReferenceSchedule, simulate
from harness.run import controller_model


def main() -> None:
    ac = load_aircraft("cessna182")
    model = controller_model(ac, 168.9, 1000.0)
    trim = model.norm.trim
    x0 = trim.state._replace(U=trim.state.U + 12.5)
    n = 4500

    plant = AnalyticPlant(ac)
    plant.reset(trim, x0)
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step(trim.controls, 0.01)
    bare = n / (time.perf_counter() - t0)

    runs = 5
    t0 = time.perf_counter()
    for _ in range(runs):
        simulate(AnalyticPlant(ac), NDIController(Gains(0.2, 1.0, 2.0), "exact", "eq34"), model, trim, x0,
                 ReferenceSchedule(trim),
                 45.0, 0.01)
    per_run = (time.perf_counter() - t0) / runs
    loop = (n + 1) / per_run
    print(f"bare analytic plant      {bare:10.0f} steps/s")
    print(f"closed loop (NDI + log)  {loop:10.0f} steps/s   ratio to bare {loop / bare:.2f}")
    print(f"one 45 s Table 3 run     {per_run * 1e3:10.1f} ms   ({45.0 / per_run:.0f}x real time)")


if __name__ == "__main__":
    main()
