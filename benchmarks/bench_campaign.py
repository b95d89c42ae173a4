"""Campaign speed, in one run (ratios, not absolute times, are the point):

- throughput in run-steps per second of `run_campaign` (in-process, and a process pool of 1 and 2
  workers) against the same runs flown one by one through the Python API (`run_scenario` in this
  process);
- the scaling from 1 to 2 workers;
- the per-sample overhead as a fraction of the sample's flight time, in this process: the flight is
  the compiled closed loop itself (`harness.loop.fastloop.fly_kernel`), the overhead everything else a
  sample costs (loading and validating it, trim, models, controllers, the loop's preparation and
  result, Jperf, its rows and file) but the judging (metrics and verdicts, `harness.run.judge_run`),
  which is printed apart. Issue 11's target for the overhead is under 5%.

    python benchmarks/bench_campaign.py [--samples 200] [--campaign campaigns/thrust_scale.yaml]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

import harness.loop.fastloop as fastloop
import harness.run as run_mod
from harness.campaign.runner import load_campaign, run_campaign
from harness.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
#: the parts of a sample's overhead printed, by where they are timed (module, function)
PARTS = (("harness.campaign.runner", "Campaign.scenario"), ("harness.loop.fastloop", "plan"),
         ("harness.loop.fastloop", "result"),
         ("harness.run", "score"), ("controllers.registry", "build"), ("harness.campaign.runner", "_rows"),
         ("harness.campaign.runner", "_write_sample"))


def small_copy(campaign: Path, samples: int, tmp: Path) -> Path:
    raw = yaml.safe_load(campaign.read_text())
    raw["samples"] = samples
    raw["scenario"] = str((campaign.parent / raw["scenario"]).resolve())
    p = tmp / campaign.name
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


def _resolve(module: str, name: str):
    import importlib

    obj = importlib.import_module(module)
    *owner, attr = name.split(".")
    for part in owner:
        obj = getattr(obj, part)
    return obj, attr


def timed_campaign(path: Path, out: Path) -> tuple[float, float, float, dict[str, float]]:
    """run_campaign in this process, one sample at a time (batch=1: the time inside the compiled loop is
    that sample's flight alone): (wall s, compiled loop s, judging s, parts s)."""
    spent: dict[str, float] = {}
    wraps = [(fastloop, "fly_kernel", "fly_kernel"), (run_mod, "judge_run", "judge_run")]
    wraps += [(*_resolve(m, n), n) for m, n in PARTS]
    saved = [(obj, attr, getattr(obj, attr)) for obj, attr, _ in wraps]

    def timing(f, label):
        def call(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - t
        return call

    for (obj, attr, label), (_, _, f) in zip(wraps, saved):
        setattr(obj, attr, timing(f, label))
    try:
        t = time.perf_counter()
        run_campaign(path, out, workers=0, progress=False, report=False, batch=1)
        wall = time.perf_counter() - t
    finally:
        for obj, attr, f in saved:
            setattr(obj, attr, f)
    loop, judging = spent.pop("fly_kernel"), spent.pop("judge_run")
    return wall, loop, judging, spent


def pooled(path: Path, out: Path, workers: int) -> float:
    """run_campaign on a pool of ``workers``, in a fresh process as the command line runs it (so the pool
    forks its workers; this process has started numba's threads), less that process's own start-up."""
    code = ("import sys, time; from harness.campaign.runner import run_campaign; t = time.perf_counter(); "
            "run_campaign(sys.argv[1], sys.argv[2], workers=int(sys.argv[3]), progress=False, report=False); "
            "print(time.perf_counter() - t)")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", code, str(path), str(out), str(workers)], check=True, env=env,
                          capture_output=True, text=True)
    return float(done.stdout.split()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "thrust_scale.yaml"))
    ap.add_argument("--samples", type=int, default=200)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as d:
        tmp = Path(d)
        path = small_copy(Path(args.campaign), args.samples, tmp)
        c = load_campaign(path)
        sc0 = c.scenario(0)
        steps = c.n_samples * len(c.controllers) * round(sc0.duration_s / sc0.dt_s)
        run_scenario(sc0)  # warm caches (critic files, compiled kernels) as a worker would have them
        run_campaign(path, tmp / "warm", workers=0, progress=False, report=False, batch=1)

        wall, loop, judging, parts = timed_campaign(path, tmp / "inproc")
        t = time.perf_counter()
        for k in range(c.n_samples):
            run_scenario(c.scenario(k))
        api = time.perf_counter() - t
        pool = {w: pooled(path, tmp / f"pool{w}", w) for w in (1, 2)}

        n = c.n_samples
        print(f"campaign {c.spec.name}: {n} samples x {len(c.controllers)} controllers x "
              f"{round(sc0.duration_s / sc0.dt_s)} steps = {steps} run-steps")
        print(f"one by one through run_scenario : {steps / api:10.0f} run-steps/s  (1.00x)")
        print(f"run_campaign in-process          : {steps / wall:10.0f} run-steps/s  ({api / wall:.2f}x, "
              "incl. validation, result files, report off)")
        for w, s in pool.items():
            print(f"run_campaign, {w} worker process{'es' if w > 1 else '  '}  : {steps / s:10.0f} run-steps/s  "
                  f"({api / s:.2f}x, incl. the workers' start-up)")
        print(f"scaling 1 -> 2 workers           : {pool[1] / pool[2]:.2f}x  (one worker flies its samples in "
              f"batches over both cores; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
        rest = wall - loop - judging  # all the campaign costs but the flights and their judging
        print(f"per-sample overhead              : {rest / loop:.1%} of the flight time ({rest / n * 1e3:.2f} ms a "
              f"sample; the compiled flight {loop / n * 1e3:.2f} ms; target under 5%: "
              f"{'met' if rest / loop < 0.05 else 'NOT met'})")
        for label, s in sorted(parts.items(), key=lambda kv: -kv[1]):
            print(f"    {label:<26} {s / n * 1e3:6.3f} ms a sample ({s / loop:.1%})")
        other = rest - sum(parts.values())
        print(f"    {'the rest':<26} {other / n * 1e3:6.3f} ms a sample ({other / loop:.1%}: trims, models, "
              "the results table, campaign.json)")
        print(f"judging the runs (metrics, verdicts): {judging / loop:.1%} of the flight time "
              f"({judging / n * 1e3:.2f} ms a sample)")


if __name__ == "__main__":
    main()
