"""JSBSim end to end: ``harness run`` of a long flight as a ratio to bare ``fdm.run()``, measured in one run.

    python3 benchmarks/bench_jsbsim_e2e.py [--seconds 900] [--pairs 1] [--modes default,no-plots,...] [--stages]
        [--samples N] [--write-bytecode]

The flight is issue 25's: SNAC-NDI+ABC on JSBSim's c172p, ``dt_s: 0.01``, ``jsbsim: {fdm_rate_hz: 200}``,
a 10 ft/s speed step at 5 s, ``--seconds`` long. Each mode runs ``python -m harness run FILE --plant jsbsim``
as a subprocess (start-up, trim, flight, analysis and the mode's outputs all included), paired with the
yardstick timed just before it in this process: the trimmed FDM stepped ``fdm.run()`` at 200 Hz for the same
simulated time and nothing else (:func:`bench_jsbsim.bare`). Pairing keeps the ratio meaningful on a machine
whose load drifts; with ``--pairs`` above 1 the median of the pairs' ratios is printed.

Two ratios per mode: wall clock (the target's, issue 25: at least 0.5, moonshot 0.7) and CPU time (the
subprocess's user + system, its plots' child included, against the yardstick's; on a shared machine the steadier
one). ``harness run`` draws the figures in a child process on another core (:mod:`harness.report.plotter`), so on
an idle machine the wall ratio is the higher. ``--stages`` then prints where the default run's CPU
time goes, stage by stage, in one fresh interpreter; ``--samples N`` times N 45 s samples of the same flight as
one campaign worker flies them (warm), against bare stepping for 45 s. Not collected by pytest.

Each mode is timed twice per pair: with an empty user cache (``cold``: a fresh ``$HARNESS_CACHE_DIR``, so the thrust
map and the trim's linearisation are measured, as on a first run) and then with the cache that run filled
(``warm``: every later run of the same aircraft, condition and code). ``--stages`` prints both too.

Where the environment sets ``PYTHONDONTWRITEBYTECODE`` (this project's development machine does), every run
compiles the project's modules from source (about 0.2 s of its start-up, which an installed package does not
pay); the header says so, and ``--write-bytecode`` runs the subprocesses with it unset, as a default Python does
(the first such run writes the caches: run it twice).
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_jsbsim import bare  # a sibling module: the scripts run as python benchmarks/X.py

from aircraft_models.aircraft import load_aircraft
from aircraft_models.jsbsim.plant import JSBSimPlant

FDM_HZ = 200.0
TARGET, MOONSHOT = 0.5, 0.7
#: mode -> the ``harness run`` options it adds
MODES = {"default": [], "no-plots": ["--no-plots"], "csv": ["--format", "csv"], "parquet": ["--format", "parquet"],
         "no-plots-parquet": ["--no-plots", "--format", "parquet"], "no-plots-csv": ["--no-plots", "--format", "csv"]}

SCENARIO = """name: jsbsim_e2e
description: "issue 25's long JSBSim flight (benchmarks/bench_jsbsim_e2e.py)"
aircraft: cessna182
plant: jsbsim
trim: {{airspeed_fps: 168.9, altitude_ft: 1000}}
duration_s: {seconds}
dt_s: 0.01
jsbsim: {{fdm_rate_hz: 200}}
commands:
  - {{channel: U, time_s: 5.0, size: 10.0}}
controllers: [snac_ndi+abc]
gains: {{ku: 0.2, kq: 1.0, ktheta: 2.0}}
"""


def yardstick(plant: JSBSimPlant, trim, seconds: float) -> tuple[float, float]:
    """Wall and CPU seconds of bare ``fdm.run()`` at :data:`FDM_HZ` over ``seconds`` (one timing)."""
    c0 = time.process_time()
    wall = bare(plant, trim, 1.0 / FDM_HZ, seconds, 1)
    return wall, time.process_time() - c0


#: the subprocesses write and read bytecode (``--write-bytecode``)
BYTECODE = False


def cache_env(cache: Path) -> dict[str, str]:
    """The environment with the user cache (:mod:`aircraft_models.cache`) at ``cache`` (and without
    ``PYTHONDONTWRITEBYTECODE`` under ``--write-bytecode``)."""
    env = {**os.environ, "HARNESS_CACHE_DIR": str(cache)}
    if BYTECODE:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def harness_run(scenario: Path, out: Path, options: list[str], cache: Path) -> tuple[float, float]:
    """Wall and CPU (user + system) seconds of one ``harness run`` subprocess with its user cache at ``cache``;
    raises if it fails."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "harness", "run", str(scenario), "--plant", "jsbsim", "--out", str(out), *options]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, env=cache_env(cache))
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode not in (0, 1, 3):  # 1/3: a verdict, still a complete result
        raise SystemExit(f"harness run {' '.join(options)} failed ({done.returncode}): {done.stderr.strip()[-400:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=900.0, help="simulated seconds of the flight")
    ap.add_argument("--pairs", type=int, default=1, help="yardstick + run pairs per mode (median ratio)")
    ap.add_argument("--modes", default="default,no-plots,parquet,no-plots-parquet",
                    help=f"comma-separated, of {', '.join(MODES)}")
    ap.add_argument("--stages", action="store_true", help="then the default run's CPU time stage by stage")
    ap.add_argument("--samples", type=int, default=0, help="then N 45 s campaign samples flown in this process")
    ap.add_argument("--write-bytecode", action="store_true", help="run with PYTHONDONTWRITEBYTECODE unset")
    a = ap.parse_args(argv)
    global BYTECODE
    BYTECODE = a.write_bytecode
    modes = [m for m in a.modes.split(",") if m]  # --modes "": the extra sections only
    unknown = [m for m in modes if m not in MODES]
    if unknown:
        ap.error(f"unknown mode {unknown[0]!r}: one of {', '.join(MODES)}")
    aircraft = load_aircraft("c172p")
    plant = JSBSimPlant.for_model(aircraft, fdm_rate_hz=FDM_HZ)
    trim = plant.trim(aircraft.design_condition.airspeed_fps, aircraft.design_condition.altitude_ft)
    plant.reset(trim, trim.state)  # the thrust map, outside the timings
    work = Path(tempfile.mkdtemp(prefix="bench-jsbsim-e2e-"))
    try:
        scenario = work / "jsbsim_e2e.yaml"
        scenario.write_text(SCENARIO.format(seconds=a.seconds), encoding="utf-8")
        rows = []
        for mode in modes:
            pairs: dict[str, list] = {"cold": [], "warm": []}
            for i in range(a.pairs):
                cache = work / f"cache-{mode}-{i}"  # empty: the cold run fills it, the warm run reads it
                for state in ("cold", "warm"):
                    print(f"  {mode}, {state} cache: pair {i + 1}/{a.pairs} ...", file=sys.stderr, flush=True)
                    base = yardstick(plant, trim, a.seconds)
                    run = harness_run(scenario, work / f"out-{mode}", MODES[mode], cache)
                    pairs[state].append((base, run))
            med = statistics.median
            for state, ps in pairs.items():
                rows.append((mode, state, med(r[0] for _, r in ps), med(r[1] for _, r in ps),
                             med(b[0] / r[0] for b, r in ps), med(b[1] / r[1] for b, r in ps),
                             med(b[0] for b, _ in ps)))
    finally:
        plant.close()
        shutil.rmtree(work, ignore_errors=True)
    if rows:
        table(rows, a.seconds, a.pairs)
    if a.stages:
        stages(a.seconds)
    if a.samples:
        samples(a.samples)


def table(rows: list[tuple], seconds: float, pairs: int) -> None:
    """The modes' figures beside the target."""
    no_pyc = bool(os.environ.get("PYTHONDONTWRITEBYTECODE")) and not BYTECODE
    print(f"harness run, SNAC-NDI+ABC on JSBSim c172p, {seconds:g} s at dt 0.01 s, FDM {FDM_HZ:g} Hz; "
          f"yardstick: bare fdm.run() for the same {seconds:g} s; median of {pairs} pair(s); "
          + ("PYTHONDONTWRITEBYTECODE set: every import compiles from source (--write-bytecode: unset)" if no_pyc
             else "bytecode cached"))
    print(f"{'mode':18} {'cache':5} {'options':32} {'bare s':>7} {'run s':>7} {'cpu s':>7} {'wall ratio':>10} "
          f"{'cpu ratio':>9}  target {TARGET} (moonshot {MOONSHOT})")
    for mode, state, wall, cpu, r_wall, r_cpu, bare_s in rows:
        verdict = "moonshot met" if r_wall >= MOONSHOT else "met" if r_wall >= TARGET else "NOT met"
        print(f"{mode:18} {state:5} {' '.join(MODES[mode]) or '(none)':32} {bare_s:7.2f} {wall:7.2f} "
              f"{cpu:7.2f} {r_wall:10.2f} {r_cpu:9.2f}  {verdict}")


def samples(n: int, seconds: float = 45.0) -> None:
    """A JSBSim campaign's samples as one worker flies them: ``run_scenario`` of the flight at ``seconds``, in
    this process after one warm-up sample (thrust map, margins and compiled code cached), against bare
    ``fdm.run()`` for the same time; what is left over is the sample's set-up (aircraft copy, FDM loads, trims)
    and judging."""
    import yaml

    from harness.run import run_scenario
    from harness.scenario import parse_scenario

    sc = parse_scenario(yaml.safe_load(SCENARIO.format(seconds=seconds)))
    aircraft = load_aircraft("c172p")
    plant = JSBSimPlant.for_model(aircraft, fdm_rate_hz=FDM_HZ)
    trim = plant.trim(aircraft.design_condition.airspeed_fps, aircraft.design_condition.altitude_ft)
    plant.reset(trim, trim.state)
    run_scenario(sc, "jsbsim")  # warm-up
    walls, cpus, bare_walls, bare_cpus = [], [], [], []
    for _ in range(n):
        w, c = yardstick(plant, trim, seconds)
        bare_walls.append(w)
        bare_cpus.append(c)
        t0, c0 = time.perf_counter(), time.process_time()
        run_scenario(sc, "jsbsim")
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    plant.close()
    med = statistics.median
    print(f"campaign samples ({seconds:g} s, one worker, median of {n}): run_scenario {med(walls):.3f} s wall, "
          f"{med(cpus):.3f} s CPU; bare fdm.run() {med(bare_walls):.3f} s, {med(bare_cpus):.3f} s CPU; "
          f"ratio {med(b / w for b, w in zip(bare_walls, walls)):.2f} wall, "
          f"{med(b / c for b, c in zip(bare_cpus, cpus)):.2f} CPU")


#: run in a fresh interpreter (imports and per-process caches cold, as in ``harness run``): the CPU seconds of
#: each stage of the default ``harness run``, printed one per line as "stage<TAB>seconds"
_STAGES = """
import sys, tempfile, time
from pathlib import Path
c = time.process_time()
def lap(name):
    global c
    now = time.process_time()
    print(f"{name}\t{now - c:.3f}", flush=True)
    c = now
import harness.cli.main, harness.run, harness.report.results as res
from harness.scenario import load_scenario
lap("imports (harness run's)")
from aircraft_models.trim import keep_on_disk
keep_on_disk()  # harness run's way: its analytic trims in the user cache
import harness.run as hr
from harness.report.plotter import Plotter
plotter = Plotter.start()  # harness run's way: forked before the flight, the children import matplotlib meanwhile
real_sim, real_an = hr.simulate, hr.analyse_run
def sim(*a, **k):
    lap("scenario, trim, model, plant")
    out = real_sim(*a, **k)
    lap("flight (thrust map and the closed loop)")
    return out
def an(*a, **k):
    lap("scoring and metrics")
    out = real_an(*a, **k)
    lap("margins (warm: the disk cache; cold: python-control, linearisation)")
    return out
hr.simulate, hr.analyse_run = sim, an
outcome = hr.run_scenario(load_scenario(sys.argv[1]), "jsbsim")
d = Path(tempfile.mkdtemp())
res.write_timeseries(outcome, d / "t.csv", "csv")
lap("timeseries.csv")
res.write_timeseries(outcome, d / "t.parquet", "parquet")
lap("timeseries.parquet (instead)")
from harness.report.plots import plot_outcome
import matplotlib.pyplot
lap("matplotlib import")
plot_outcome(outcome, d)
lap("plots (both figures)")
w = time.perf_counter()  # harness run's way: the figures in the children while this process writes the CSV
(d / "p").mkdir()
if plotter is not None:
    plotter.draw(outcome, d / "p")
res.write_timeseries(outcome, d / "p" / "t.csv", "csv")
if plotter is not None:
    plotter.wait()
    plotter.close()
else:
    plot_outcome(outcome, d / "p")
print(f"CSV beside the plots' children (harness run's way), wall s\t{time.perf_counter() - w:.3f}", flush=True)
c = time.process_time()
"""


def stages(seconds: float) -> None:
    """Where the default run's CPU time goes, stage by stage, beside the yardstick (one fresh interpreter)."""
    aircraft = load_aircraft("c172p")
    plant = JSBSimPlant.for_model(aircraft, fdm_rate_hz=FDM_HZ)
    trim = plant.trim(aircraft.design_condition.airspeed_fps, aircraft.design_condition.altitude_ft)
    plant.reset(trim, trim.state)
    _, base_cpu = yardstick(plant, trim, seconds)
    plant.close()
    with tempfile.TemporaryDirectory(prefix="bench-jsbsim-stages-") as tmp:
        scenario = Path(tmp) / "jsbsim_e2e.yaml"
        scenario.write_text(SCENARIO.format(seconds=seconds), encoding="utf-8")
        runs = {}
        for state in ("cold", "warm"):  # the same cache: the cold run fills it
            done = subprocess.run([sys.executable, "-c", _STAGES, str(scenario)], capture_output=True, text=True,
                                  env=cache_env(Path(tmp) / "cache"))
            if done.returncode:
                raise SystemExit(f"stages failed: {done.stderr.strip()[-400:]}")
            runs[state] = [line.split("\t") for line in done.stdout.splitlines()]
    print(f"stages of the default run, CPU s in one fresh interpreter, one after the other (yardstick: bare "
          f"fdm.run() {base_cpu:.2f} s; the 0.5 target leaves {base_cpu / TARGET:.2f} s for the whole run); the last "
          "line: the CSV and the plots as harness run writes them, side by side (harness.report.plotter: a child a "
          "figure, forked before the flight), wall s")
    print(f"  {'stage':68} {'cold':>6} {'warm':>6}")
    for (name, cold), (_, warm) in zip(runs["cold"], runs["warm"]):
        print(f"  {name:68} {float(cold):6.2f} {float(warm):6.2f}")


if __name__ == "__main__":
    main()
