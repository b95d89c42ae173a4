"""The compiled flight and the judging of one campaign sample, per step and per sample, in one run (issue 25
item 3: what a 45 s analytic sample costs a core).

For ``--samples`` samples of campaigns/nominal_calm.yaml at 45 s (dt 0.01 s: 4501 steps), each controller:

- the flight: the compiled closed loop alone (:func:`harness.loop.fastloop.fly` on the sample's plan), per
  step and per sample;
- the judging (:func:`harness.run.judge_run`: metrics, verdicts) per sample, and of it
  :func:`harness.judge.metrics.run_metrics` and :func:`harness.judge.detector.detect_oscillations`;
- the whole sample in this process (:func:`harness.run.run_scenario` of its one controller: setup, flight,
  Eq. 42, judging), per sample.

Times are the CPU time of this thread (``time.thread_time``: on a machine others load, what a wall clock adds
while the thread waits is not the code's), the best of ``--repeat``, on one core (numba's threads set to 1),
summed over the samples.

    PYTHONPATH=$PWD python benchmarks/bench_kernel.py [--samples 10] [--repeat 5] [--controllers ndi snac_ndi+abc]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import _timing  # a sibling module: the scripts run as python benchmarks/X.py

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ("ndi", "snac_ndi", "snac_ndi+abc")


def main() -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_campaign import FORTY_FIVE, NOMINAL, small_copy  # type: ignore[import-not-found]

    import harness.judge.metrics as metrics
    import harness.loop.fastloop as fl
    from aircraft_models.jit import numba
    from harness import run as run_mod
    from harness.campaign.runner import load_campaign

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    a = ap.parse_args()
    numba.set_num_threads(1)
    print(f"{a.samples} samples of {NOMINAL.name} at 45 s (dt 0.01 s); best of {a.repeat}, one core "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory(prefix="bench_kernel_") as d:
        camp = load_campaign(small_copy(NOMINAL, a.samples, Path(d), controllers=list(a.controllers),
                                        dispersions=FORTY_FIVE))
        for entry in a.controllers:
            fly = judging = whole = in_metrics = in_detector = 0.0
            steps = 0
            for k in range(camp.n_samples):
                sc = camp.scenario(k).model_copy(update={"controllers": [entry]})
                plans: list = []
                real = fl.plan  # the plan simulate makes for the run, captured as it plans it

                def capture(*args, real=real, plans=plans, **kw):
                    plans.append(real(*args, **kw))
                    return plans[-1]

                fl.plan = capture  # type: ignore[assignment]
                try:
                    outcome = run_mod.run_scenario(sc)  # warms the caches (critic, compiled kernels)
                finally:
                    fl.plan = real
                assert plans and plans[0] is not None, "the sample did not take the compiled loop"
                p, result = plans[0], outcome.runs[0]
                setup = run_mod.prepare_scenario(sc)
                steps += p.n + 1
                fly += best(lambda: fl.fly(p), a.repeat)  # noqa: B023  (called within this iteration)
                judging += best(lambda: run_mod.judge_run(result, sc, setup.criteria, setup.aircraft,  # noqa: B023
                                                          setup.plant_trim, setup.notices), a.repeat)
                def measure(r=result, sc=sc, setup=setup):
                    return run_mod.measure_run(r, sc, setup.aircraft, setup.plant_trim)

                in_metrics += best(measure, a.repeat)
                in_detector += _detector_time(metrics, measure, best, a.repeat)
                whole += best(lambda: run_mod.run_scenario(sc), a.repeat)  # noqa: B023
            n = camp.n_samples
            print(f"{entry:13s} flight {1e6 * fly / steps:5.2f} us a step, {1e3 * fly / n:6.2f} ms a sample; "
                  f"judging {1e3 * judging / n:5.2f} ms a sample ({judging / fly:4.0%} of the flight; run_metrics "
                  f"{1e3 * in_metrics / n:.2f}, of it detect_oscillations {1e3 * in_detector / n:.2f}); "
                  f"whole sample in-process {1e3 * whole / n:6.2f} ms")


def best(fn, repeat: int) -> float:
    """The least CPU time of this thread over ``repeat`` calls of ``fn()``, seconds."""
    return _timing.best(fn, repeat, clock=time.thread_time)


def _detector_time(metrics, measure, best, repeat: int) -> float:
    """The oscillation detector's time over the calls ``measure`` (a run_metrics call) makes of it, their
    arguments captured by one call."""
    calls, real = [], metrics.detect_oscillations

    def spy(*args, **kw):
        calls.append((args, kw))
        return real(*args, **kw)

    metrics.detect_oscillations = spy
    try:
        measure()
    finally:
        metrics.detect_oscillations = real
    return sum(best(lambda: real(*args, **kw), repeat) for args, kw in calls)  # noqa: B023


if __name__ == "__main__":
    main()
