"""Campaign speed, in one run (ratios, not absolute times, are the point):

- throughput in run-steps per second of `run_campaign` (in-process, and a process pool of 1 and 2
  workers) against the same runs flown one by one through the Python API (`run_scenario` in this
  process); the scaling from 1 to 2 workers;
- the per-sample overhead as a fraction of the sample's flight time, in this process on one core, at the
  campaign's own batch size: the flight is the compiled closed loop itself
  (`harness.loop.fastloop.fly_kernel`), the overhead everything else a sample costs (validating it, trim,
  models, controllers, the loop's preparation and result, Jperf, its rows, its share of a part file and
  of the results table, and its share of what a campaign pays once: campaign.json, the table read back) but
  the judging (metrics and verdicts, `harness.run.judge_run`), which is printed apart. Each part is printed
  beside the target (what a batch's samples share, `harness.run.prepare_scenario`'s memo, is made once a
  batch and counted in the part that makes it). Issue 25's target for the overhead is under 5%;
- (``--throughput``) end to end on the command line (`harness campaign --workers 2`, start-up, validation,
  results and report included): 45 s NDI samples (projected to 100 000 from ``--ndi-samples``; target
  under 10 min) and 1000 x 45 s `snac_ndi+abc` samples (target under 5 s, moonshot 3 s);
- (``--dask``) a LocalCluster of 1 and 2 worker processes: the scaling efficiency from 1 to 2 workers and
  the overhead of a task (a batch of samples whose flyer does not fly: scheduling, transfer, the part file);
- (``--memory N``) the peak RSS of an N-sample analytic campaign (default 100 000; target under 1 GB),
  its parent and its largest worker.

    python benchmarks/bench_campaign.py [--samples 100] [--throughput] [--dask] [--memory [N]]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

import harness.loop.fastloop as fastloop
import harness.run as run_mod
from harness.campaign import runner
from harness.campaign.runner import load_campaign, run_campaign
from harness.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
#: the parts of a sample's overhead printed, by where they are timed (module, function)
PARTS = (("harness.campaign.runner", "Campaign.scenario"), ("harness.run", "prepare_scenario"),
         ("harness.loop.simulate", "start"), ("harness.loop.fastloop", "plan"), ("harness.loop.fastloop", "result"),
         ("harness.run", "score"), ("controllers.registry", "build"), ("harness.campaign.runner", "_rows"),
         ("harness.campaign.runner", "_write_part"), ("harness.campaign.runner", "write_results"),
         ("harness.campaign.runner", "load_results"), ("harness.campaign.runner", "_write_outputs"))
#: what each part is, printed beside it
ABOUT = {"Campaign.scenario": "the sample's schema validation", "prepare_scenario": "trim, model, reference, "
         "Eq. 42's desired points, layer, criteria (shared by a batch)", "start": "plant, layer, controller reset",
         "plan": "the compiled loop's arrays", "result": "the RunResult of the log", "score": "Eqs. 42, 13",
         "build": "the controllers", "_rows": "the sample's rows", "_write_part": "its share of a part file",
         "write_results": "results.parquet from the parts", "load_results": "the table read back (once a campaign)",
         "_write_outputs": "campaign.json, git's commit (once a campaign)"}
TARGET_OVERHEAD = 0.05
TARGET_NDI_S, TARGET_SNAC_S, MOONSHOT_SNAC_S, TARGET_RSS_MB = 600.0, 5.0, 3.0, 1024.0


def small_copy(campaign: Path, samples: int, tmp: Path, **fields) -> Path:
    """The campaign with ``samples`` per cell (and ``fields`` set: ``controllers``, extra ``dispersions``)."""
    raw = yaml.safe_load(campaign.read_text())
    raw["samples"] = samples
    raw["scenario"] = str((campaign.parent / raw["scenario"]).resolve())
    extra = fields.pop("dispersions", {})
    raw.update(fields)
    raw["dispersions"] = {**raw.get("dispersions", {}), **extra}
    p = tmp / f"{raw['name']}_{samples}.yaml"
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


def _resolve(module: str, name: str) -> tuple[Any, str]:
    import importlib

    obj = importlib.import_module(module)
    *owner, attr = name.split(".")
    for part in owner:
        obj = getattr(obj, part)
    return obj, attr


def timed_campaign(path: Path, out: Path) -> tuple[float, float, float, dict[str, float]]:
    """run_campaign in this process on one core (numba's threads at 1, so the batch's samples fly one after
    another and the time inside the compiled loop is each flight alone), at the campaign's own batch size:
    (wall s, compiled loop s, judging s, parts s)."""
    from aircraft_models.jit import numba

    spent: dict[str, float] = {}
    wraps: list[tuple[Any, str, str]] = [(fastloop, "fly_kernel", "fly_kernel"), (run_mod, "judge_run", "judge_run")]
    wraps += [(obj, attr, n) for m, n in PARTS for obj, attr in [_resolve(m, n)]]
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
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        t = time.perf_counter()
        run_campaign(path, out, workers=0, progress=False, report=False)
        wall = time.perf_counter() - t
    finally:
        numba.set_num_threads(threads)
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


def cli(path: Path, out: Path, workers: int = 2) -> dict:
    """``harness campaign PATH --out OUT --workers N`` in a fresh process, end to end (start-up, validation,
    results, report): wall s, the peak RSS (MB) of that process and of its largest child (a worker), and
    campaign.json's flying wall time."""
    # the console script's own steps (harness.__main__.run), with the peak RSS printed before it leaves
    code = ("import resource, sys, time; t = time.perf_counter(); sys.argv = ['harness', *sys.argv[1:]]\n"
            "from harness.__main__ import leave, main\n"
            "code = main()\n"
            "print('BENCH', time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
            "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
            "leave(code)")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, "campaign", str(path), "--out", str(out),
                           "--workers", str(workers)], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if done.returncode:
        raise SystemExit("harness campaign failed: " + " | ".join(done.stderr.strip().splitlines()[-4:]))
    line = next(ln for ln in done.stdout.splitlines() if ln.startswith("BENCH"))
    _, _, rss, child = line.split()
    flying = json.loads((out / "campaign.json").read_text())["timing"]["flying_wall_s"]
    return {"wall": wall, "rss_mb": int(rss) / 1024, "child_rss_mb": int(child) / 1024, "flying": flying}


def load() -> str:
    return f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"


def overhead_section(args, tmp: Path) -> None:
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
    pool = {w: pooled(path, tmp / f"pool{w}", w) for w in (1, 2)} if not args.no_pool else {}

    n = c.n_samples
    print(f"campaign {c.spec.name}: {n} samples x {len(c.controllers)} controllers x "
          f"{round(sc0.duration_s / sc0.dt_s)} steps = {steps} run-steps ({load()})")
    print(f"one by one through run_scenario : {steps / api:10.0f} run-steps/s  (1.00x)")
    print(f"run_campaign in-process, 1 core  : {steps / wall:10.0f} run-steps/s  ({api / wall:.2f}x, "
          "incl. validation, part files, the results table; report off)")
    for w, s in pool.items():
        print(f"run_campaign, {w} worker process{'es' if w > 1 else '  '}  : {steps / s:10.0f} run-steps/s  "
              f"({api / s:.2f}x, incl. the workers' start-up)")
    if pool:
        print(f"scaling 1 -> 2 workers           : {pool[1] / pool[2]:.2f}x  (one worker flies its samples in "
              "batches over both cores)")
    rest = wall - loop - judging  # all the campaign costs but the flights and their judging
    print(f"per-sample overhead              : {rest / loop:.1%} of the flight time ({rest / n * 1e3:.2f} ms a "
          f"sample; the compiled flight {loop / n * 1e3:.2f} ms; target under {TARGET_OVERHEAD:.0%}: "
          f"{'met' if rest / loop < TARGET_OVERHEAD else 'NOT met'}; "
          f"batch {runner._batch_size(None, n, 0, 'analytic')})")
    print(f"    {'its parts':<26} ms a sample (of the flight time; all together: target under {TARGET_OVERHEAD:.0%})")
    for label, s in sorted(parts.items(), key=lambda kv: -kv[1]):
        print(f"    {label:<26} {s / n * 1e3:6.3f}      ({s / loop:5.1%})  {ABOUT.get(label, '')}")
    other = rest - sum(parts.values())
    print(f"    {'the rest':<26} {other / n * 1e3:6.3f}      ({other / loop:5.1%})  plants, the runs' loop in Python, "
          "the executor, the output directory")
    print(f"judging the runs (metrics, verdicts): {judging / loop:.1%} of the flight time "
          f"({judging / n * 1e3:.2f} ms a sample)")


NOMINAL = ROOT / "campaigns" / "nominal_calm.yaml"
FORTY_FIVE = {"duration_s": {"constant": 45}}


def throughput_section(args, tmp: Path) -> None:
    n = args.ndi_samples
    p = small_copy(NOMINAL, n, tmp, controllers=["ndi"], dispersions=FORTY_FIVE)
    cli(small_copy(NOMINAL, 4, tmp, controllers=["ndi"], dispersions=FORTY_FIVE), tmp / "ndi_warm")
    r = cli(p, tmp / "ndi")
    fixed = r["wall"] - r["flying"]  # start-up, validation, results table, report
    per = r["flying"] / n
    proj = fixed + per * 100_000  # the results and report grow with the samples too: a lower bound
    print(f"{n} x 45 s ndi samples, `harness campaign --workers 2`: {r['wall']:.1f} s end to end "
          f"({r['flying']:.1f} s flying, {per * 1e3:.2f} ms a sample; {load()})")
    print(f"    projected to 100 000 samples: {proj / 60:.1f} min (target under {TARGET_NDI_S / 60:.0f} min: "
          f"{'met' if proj < TARGET_NDI_S else 'NOT met'}; the flying time scaled, the rest as measured)")
    p = small_copy(NOMINAL, 1000, tmp, controllers=["snac_ndi+abc"], dispersions=FORTY_FIVE)
    cli(small_copy(NOMINAL, 4, tmp, controllers=["snac_ndi+abc"], dispersions=FORTY_FIVE), tmp / "snac_warm")
    r = cli(p, tmp / "snac")
    print(f"1000 x 45 s snac_ndi+abc samples, `harness campaign --workers 2`: {r['wall']:.1f} s end to end "
          f"({r['flying']:.1f} s flying; target under {TARGET_SNAC_S:g} s: "
          f"{'met' if r['wall'] < TARGET_SNAC_S else 'NOT met'}, moonshot {MOONSHOT_SNAC_S:g} s; {load()})")


def _not_flown(c, indices, plant):
    """A flyer that flies nothing: each sample's rows say so (what a task costs besides its flights)."""
    return [r for k in indices for r in runner._rows(c, k, plant, reason="not flown (benchmark)")]


def dask_section(args, tmp: Path) -> None:
    n = args.dask_samples
    p = small_copy(Path(args.campaign), n, tmp)
    t = {}
    saved = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"  # the workers' (spawned): one core each, so 2 workers can scale
    try:
        for w in (1, 2):
            run_campaign(p, tmp / f"dask{w}", scheduler="local", workers=w, progress=False, report=False)
            t[w] = json.loads((tmp / f"dask{w}" / "campaign.json").read_text())["timing"]["flying_wall_s"]
    finally:
        if saved is None:
            os.environ.pop("NUMBA_NUM_THREADS")
        else:
            os.environ["NUMBA_NUM_THREADS"] = saved
    eff = t[1] / (2 * t[2])
    print(f"dask LocalCluster, {n} samples, one thread a worker: 1 worker {t[1]:.1f} s, 2 workers {t[2]:.1f} s "
          f"flying: scaling {t[1] / t[2]:.2f}x, efficiency {eff:.0%} ({load()})")
    tasks = args.dask_tasks
    q = small_copy(Path(args.campaign), tasks, tmp)
    for label, kw in (("dask LocalCluster, 1 worker", {"scheduler": "local", "workers": 1}),
                      ("process pool, 1 worker     ", {"workers": 1})):
        out = tmp / f"noop_{label.split()[0]}"
        run_campaign(q, out, progress=False, report=False, flyer=_not_flown, batch=1, **kw)
        s = json.loads((out / "campaign.json").read_text())["timing"]["flying_wall_s"]
        print(f"overhead per task, {label}: {s / tasks * 1e3:.2f} ms ({tasks} tasks of one sample that is not "
              "flown: scheduling, transfer, its part file)")


def memory_section(args, tmp: Path) -> None:
    n = args.memory
    # short flights (the last command at 20 s, 420 steps): the memory is the campaign's, not the flights'
    p = small_copy(NOMINAL, n, tmp, controllers=["ndi"],
                   dispersions={"duration_s": {"constant": 21}, "dt_s": {"constant": 0.05}})
    r = cli(p, tmp / "memory")
    print(f"{n} x 21 s ndi samples (dt 0.05 s), `harness campaign --workers 2`: peak RSS {r['rss_mb']:.0f} MB "
          f"(the campaign's process), {r['child_rss_mb']:.0f} MB (its largest worker); "
          f"target under {TARGET_RSS_MB:.0f} MB: "
          f"{'met' if max(r['rss_mb'], r['child_rss_mb']) < TARGET_RSS_MB else 'NOT met'} "
          f"({r['wall']:.0f} s end to end, {r['flying']:.0f} s flying; {load()})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "thrust_scale.yaml"))
    ap.add_argument("--samples", type=int, default=100, help="samples of the overhead section")
    ap.add_argument("--no-pool", action="store_true", help="skip the 1- and 2-worker pools of the overhead section")
    ap.add_argument("--throughput", action="store_true", help="the end-to-end targets (minutes)")
    ap.add_argument("--ndi-samples", type=int, default=2000, help="45 s ndi samples flown for the projection")
    ap.add_argument("--dask", action="store_true", help="LocalCluster scaling and the overhead per task")
    ap.add_argument("--dask-samples", type=int, default=100)
    ap.add_argument("--dask-tasks", type=int, default=200)
    ap.add_argument("--memory", type=int, nargs="?", const=100_000, help="peak RSS of an N-sample campaign")
    ap.add_argument("--only", action="store_true", help="only the sections asked for (not the overhead)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as d:
        tmp = Path(d)
        if not args.only:
            overhead_section(args, tmp)
        if args.throughput:
            throughput_section(args, tmp)
        if args.dask:
            dask_section(args, tmp)
        if args.memory:
            memory_section(args, tmp)


if __name__ == "__main__":
    main()
