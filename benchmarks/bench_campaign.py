"""Campaign speed, in one run (ratios, not absolute times, are the point):

- throughput in run-steps per second of `run_campaign` (process pool, 1 and 2 workers) against the
  same runs flown one by one through the Python API (`run_scenario` in this process);
- the scaling from 1 to 2 workers;
- the per-sample overhead (everything but the closed loop: loading and validating the sample, trim,
  model and controller building, scoring, writing the sample's rows) as a fraction of the sample's
  flight time (the time inside `simulate`), measured in this process. Must stay under 5%.

    PYTHONPATH=$PWD python benchmarks/bench_campaign.py [--samples 8] [--campaign campaigns/thrust_scale.yaml]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import yaml

import harness.run as run_mod
from harness.campaign import load_campaign, run_campaign
from harness.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]


def small_copy(campaign: Path, samples: int, tmp: Path) -> Path:
    raw = yaml.safe_load(campaign.read_text())
    raw["samples"] = samples
    raw["scenario"] = str((campaign.parent / raw["scenario"]).resolve())
    p = tmp / campaign.name
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


def _import_harness(_: int) -> None:
    import harness.campaign
    import harness.run  # noqa: F401


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "thrust_scale.yaml"))
    ap.add_argument("--samples", type=int, default=24)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as d:
        tmp = Path(d)
        path = small_copy(Path(args.campaign), args.samples, tmp)
        c = load_campaign(path)
        sc0 = c.scenario(0)
        steps = c.n_samples * len(c.controllers) * round(sc0.duration_s / sc0.dt_s)
        run_scenario(sc0)  # warm caches (critic files, imports) as a worker would have them

        # the per-sample overhead: time outside the closed loop, in this process; the judging of each run
        # (metrics and verdicts, harness.run.judge_run where the verdicts are built) is counted apart
        spent = {"simulate": 0.0, "judge_run": 0.0}
        originals = {name: getattr(run_mod, name) for name in spent if hasattr(run_mod, name)}

        def timed(name):
            f = originals[name]

            def call(*a, **k):
                t = time.perf_counter()
                try:
                    return f(*a, **k)
                finally:
                    spent[name] += time.perf_counter() - t
            return call

        for name in originals:
            setattr(run_mod, name, timed(name))
        try:
            t = time.perf_counter()
            # batch=1: one sample at a time, so the time inside simulate is that sample's flight alone (in a
            # batch, the threads' simulate calls wait for the whole batch's compiled flight)
            run_campaign(path, tmp / "inproc", workers=0, progress=False, report=False, batch=1)
            inproc = time.perf_counter() - t
            import json
            flying = json.loads((tmp / "inproc" / "campaign.json").read_text())["timing"]["flying_wall_s"]
        finally:
            for name, f in originals.items():
                setattr(run_mod, name, f)
        in_loop, judging = spent["simulate"], spent["judge_run"]

        t = time.perf_counter()
        for k in range(c.n_samples):
            run_scenario(c.scenario(k))
        api = time.perf_counter() - t

        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        t = time.perf_counter()
        with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
            list(ex.map(_import_harness, range(2)))
        startup = time.perf_counter() - t

        pool = {}
        for w in (1, 2):
            t = time.perf_counter()
            run_campaign(path, tmp / f"pool{w}", workers=w, progress=False, report=False)
            pool[w] = time.perf_counter() - t

        print(f"campaign {c.spec.name}: {c.n_samples} samples x {len(c.controllers)} controllers x "
              f"{round(sc0.duration_s / sc0.dt_s)} steps = {steps} run-steps")
        print(f"one by one through run_scenario : {steps / api:10.0f} run-steps/s  (1.00x)")
        print(f"run_campaign in-process          : {steps / inproc:10.0f} run-steps/s  ({api / inproc:.2f}x, "
              "incl. validation, result files, report off)")
        for w, s in pool.items():
            print(f"run_campaign, {w} worker process{'es' if w > 1 else '  '}  : {steps / s:10.0f} run-steps/s  "
                  f"({api / s:.2f}x, incl. process start-up)")
        print(f"scaling 1 -> 2 workers           : {pool[1] / pool[2]:.2f}x  (a 2-process spawn pool takes "
              f"{startup:.1f} s to start and import the harness; load average {os.getloadavg()[0]:.1f} "
              f"on {os.cpu_count()} cores)")
        rest = flying - in_loop - judging
        print(f"per-sample overhead              : {rest / in_loop:.1%} of the flight time "
              f"({rest / c.n_samples * 1e3:.1f} ms per sample, flight {in_loop / c.n_samples * 1e3:.0f} ms): loading "
              "and validating the sample, trim, models, controllers, Jperf, writing its rows")
        if "judge_run" in originals:
            print(f"judging the runs (metrics, verdicts): {judging / in_loop:.1%} of the flight time "
                  f"({judging / c.n_samples * 1e3:.1f} ms per sample)")


if __name__ == "__main__":
    main()
