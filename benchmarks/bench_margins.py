"""Stability margins' cost (issue 21: one controller's margins on the analytic plant under 1 s), in one run:

- linearising one controller's closed loop about the trim and taking the margins of its elevator and
  throttle loops (harness.analysis.linear, harness.analysis.margins), fresh each time (no per-process cache);
- the same through a judged run of a campaign sample (harness.analysis.analyse_run: cached about the trim);
- a multisine sweep of the elevator loop in the nonlinear simulation (harness.analysis.sweep), for scale.

    PYTHONPATH=$PWD python benchmarks/bench_margins.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from _timing import best  # a sibling module: the scripts run as python benchmarks/X.py

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    t = time.perf_counter()
    import control  # noqa: F401  (what every process pays once)

    import_s = time.perf_counter() - t
    from harness.analysis import analyse_run
    from harness.analysis.linear import linearise_loop
    from harness.analysis.margins import loop_margins
    from harness.analysis.sweep import sweep_loop
    from harness.run import run_scenario
    from harness.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "pitch_margins.yaml")
    sc = sc.model_copy(update={"analysis": sc.analysis.model_copy(update={"handling_qualities": False})})
    run_scenario(sc)  # compile, trim caches
    print(f"import control (once per process)        : {import_s * 1e3:8.1f} ms")
    for entry in ("ndi", "snac_ndi+abc"):
        def fresh(entry=entry):
            cl = linearise_loop(sc, entry, "analytic")
            return [loop_margins(cl.loop(b)) for b in ("elevator", "throttle")]
        print(f"{entry:<14} margins, fresh (target < 1 s)  : {best(fresh, args.repeat) * 1e3:8.1f} ms")
    run = run_scenario(sc.model_copy(update={"controllers": ["ndi"]})).runs[0]
    cached = best(lambda: analyse_run(sc, run), args.repeat)
    print(f"ndi            margins, cached in a run     : {cached * 1e3:8.3f} ms")
    hq = sc.model_copy(update={"analysis": sc.analysis.model_copy(update={"handling_qualities": True})})
    from harness.analysis import _AT_TRIM_CACHE  # noqa: PLC2701 (the benchmark clears it to time the fit)

    def with_hq():
        _AT_TRIM_CACHE.clear()
        analyse_run(hq, run)
    print(f"ndi            margins + handling qualities : {best(with_hq, args.repeat) * 1e3:8.1f} ms")
    t = time.perf_counter()
    sw = sweep_loop(sc, "ndi", "analytic", "elevator")
    print(f"ndi            elevator sweep, {sw.excitation.duration_s(sc.dt_s):.0f} s simulated : "
          f"{(time.perf_counter() - t) * 1e3:8.1f} ms")


if __name__ == "__main__":
    main()
