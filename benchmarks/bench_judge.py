"""Judging speed (harness.run.judge_run: the metrics of harness/judge/metrics.py and the verdicts of
harness/judge/verdicts.py) as a ratio to the flight it judges, in one run:

an in-process campaign (campaigns/thrust_scale.yaml, fewer samples, one sample at a time) with the time
inside ``simulate`` (the compiled flight), ``run_metrics`` and ``judge`` summed over its runs; best of
``--repeat`` campaigns for each. Target (issue 20): judging within 20% of the flight (issues 11, 12 asked 10%,
before the final-window swings, saturation, chatter and turbulence criteria were added).

    PYTHONPATH=$PWD python benchmarks/bench_judge.py [--samples 24] [--repeat 3]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import harness.run as run_mod
from harness.campaign.runner import load_campaign, run_campaign

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from bench_campaign import small_copy  # type: ignore[import-not-found]

    ap = argparse.ArgumentParser()
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "thrust_scale.yaml"))
    ap.add_argument("--samples", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    names = ("simulate", "run_metrics", "judge")
    originals = {name: getattr(run_mod, name) for name in names}
    best = dict.fromkeys(names, float("inf"))
    with tempfile.TemporaryDirectory(prefix="bench_judge_") as d:
        tmp = Path(d)
        path = small_copy(Path(args.campaign), args.samples, tmp)
        c = load_campaign(path)
        runs = c.n_samples * len(c.controllers)
        run_campaign(path, tmp / "warm", workers=0, progress=False, report=False, batch=1)  # compile, caches
        for rep in range(args.repeat):
            spent = dict.fromkeys(names, 0.0)

            def timed(name):
                f = originals[name]

                def call(*a, **k):
                    t = time.perf_counter()
                    try:
                        return f(*a, **k)
                    finally:
                        spent[name] += time.perf_counter() - t
                return call

            for name in names:
                setattr(run_mod, name, timed(name))
            try:
                run_campaign(path, tmp / f"run{rep}", workers=0, progress=False, report=False, batch=1)
            finally:
                for name, f in originals.items():
                    setattr(run_mod, name, f)
            for name in names:
                best[name] = min(best[name], spent[name])
    flight, metrics, verdicts = best["simulate"], best["run_metrics"], best["judge"]
    print(f"campaign {c.spec.name}: {runs} runs of {c.scenario(0).duration_s:g} s; best of {args.repeat} "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"flight (simulate)              : {flight / runs * 1e3:7.3f} ms per run   (1.00)")
    print(f"judging the runs (metrics+verdicts): {(metrics + verdicts) / runs * 1e3:7.3f} ms per run   "
          f"({(metrics + verdicts) / flight:.1%} of the flight time; target at most 20%)")
    print(f"  of which run_metrics         : {metrics / runs * 1e3:7.3f} ms   ({metrics / flight:.1%})")
    print(f"  of which judge (verdicts)    : {verdicts / runs * 1e3:7.3f} ms   ({verdicts / flight:.1%})")


if __name__ == "__main__":
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
