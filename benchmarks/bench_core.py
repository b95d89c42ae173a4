"""The compiled core's targets (issue 12), each printed as a ratio to its yardstick measured in this run.

    python benchmarks/bench_core.py [--samples 1000] [--workers 2] [--repeat 5] [--no-jsbsim] [--no-campaign]
                                    [--jsbsim-only]

1. One 45 s analytic run at dt 0.01 s in-process (plant + controller built, ``simulate`` and Eq. 42
   scored), NDI and SNAC-NDI+ABC, against the minimal compiled loop of the same closed loop (the
   compiled :func:`harness.loop.fastloop.fly_kernel` on its prepared arrays, nothing else). Target: within 2x.
2. ``harness campaign`` of ``--samples`` 45 s SNAC-NDI+ABC analytic samples on ``--workers`` processes,
   writing the results (table, report), against one compiled single run x samples. Target: under 10 s
   wall for 1000 samples on an idle 2-core machine.
3. JSBSim closed loop with SNAC-NDI+ABC (``simulate``, its fresh trimmed FDM included), the FDM at 200 Hz
   and control at 100 Hz, then at 50 Hz, against bare ``fdm.run()`` at 200 Hz over the same simulated
   time (from the same trimmed state, reset before each timing). Targets: at least 0.5 (100 Hz), 0.65
   (50 Hz); moonshot 0.8 at 100 Hz. Also printed: the ratio of the stepping alone (the loop's time less
   a reset's, timed in the same run).

Wall times are the best of ``--repeat``. Not collected by pytest.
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
from _timing import best  # a sibling module: the scripts run as python benchmarks/X.py

ROOT = Path(__file__).resolve().parents[1]
SECONDS, DT = 45.0, 0.01
FDM_HZ = 200.0  # item 3: the FDM's rate


def scenario(controller: str):
    from harness.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "engine_fail.yaml")
    return sc.model_copy(update={"duration_s": SECONDS, "dt_s": DT, "controllers": [controller]})


def single_runs(repeat: int) -> dict[str, tuple[float, float]]:
    """controller -> (in-process run s, compiled loop s)."""
    import harness.loop.fastloop as fl
    from controllers import registry
    from harness import run as run_mod
    from harness.loop.simulate import simulate

    out = {}
    for entry in ("ndi", "snac_ndi+abc"):
        sc = scenario(entry)
        outcome = run_mod.run_scenario(sc)  # warms the caches (critic, compiled kernels)
        assert outcome.runs[0].status == "ok", outcome.runs[0].reason
        aircraft = run_mod.load_aircraft(sc.aircraft)
        plant = run_mod.make_plant("analytic", aircraft)
        trim = plant.trim(sc.trim.airspeed_fps, sc.trim.altitude_ft)
        model = run_mod.controller_model(aircraft, sc.trim.airspeed_fps, sc.trim.altitude_ft)
        ref = run_mod.ReferenceSchedule(trim, [run_mod.StepCommand("U", 1.0, 16.8)])
        settings = run_mod.controller_settings(sc, aircraft)  # the one path harness run takes
        layer = run_mod.Layer(sc.failures, aircraft=aircraft, model_for=lambda a: run_mod.AffineModel(a, model.norm))
        x0 = trim.state

        def in_process():
            r = simulate(run_mod.make_plant("analytic", aircraft), registry.build(entry, settings), model, trim, x0,
                         ref, SECONDS, DT, layer)
            run_mod.score(r, trim, model)

        plans, real = [], fl.plan  # the plan simulate makes for the run, captured as it plans it
        fl.plan = lambda *a, **k: plans.append(real(*a, **k)) or plans[-1]  # type: ignore[assignment]
        try:
            in_process()
        finally:
            fl.plan = real
        p = plans[0]
        out[entry] = (best(in_process, repeat), best(lambda: fl.fly(p), repeat))
    return out


def campaign(samples: int, workers: int, tmp: Path) -> float:
    base = yaml.safe_load((ROOT / "scenarios" / "engine_fail.yaml").read_text())
    base.update(name="bench_core_base", duration_s=SECONDS, dt_s=DT, controllers=["snac_ndi+abc"])
    base.pop("paper_jperf", None)
    base.pop("paper_notes", None)
    (tmp / "base.yaml").write_text(yaml.safe_dump(base, sort_keys=False))
    (tmp / "c.yaml").write_text(yaml.safe_dump({
        "name": "bench_core", "description": "engine failure of dispersed severity, command and time",
        "scenario": str(tmp / "base.yaml"), "samples": samples, "seed": 1, "sampling": "random",
        "dispersions": {"failures.0.factor": {"uniform": [0.5, 1.0]}, "failures.0.after_s": {"uniform": [3, 20]},
                        "commands.0.size": {"uniform": [-15, 15]}}}, sort_keys=False))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "harness", "campaign", str(tmp / "c.yaml"), "--out", str(tmp / "out"),
                    "--workers", str(workers)], check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def jsbsim(repeat: int) -> dict[str, float]:
    """Wall times over SECONDS, seconds (each the best of ``repeat``, the timings interleaved so that a
    load spike hits them alike): bare fdm.run() at 200 Hz, a plant reset (fresh FDM, trim), and the
    harness's SNAC-NDI+ABC loop with the FDM at 200 Hz and control at 100 Hz and at 50 Hz."""
    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.jsbsim.plant import JSBSimPlant
    from controllers import registry
    from harness.loop.simulate import ReferenceSchedule, StepCommand, simulate
    from harness.run import controller_model, controller_settings
    from harness.scenario import parse_scenario

    aircraft = load_aircraft("c172p")
    dc = aircraft.design_condition
    model = controller_model(aircraft, dc.airspeed_fps, dc.altitude_ft)
    plants = {hz: JSBSimPlant.for_model(aircraft, control_dt_s=1.0 / hz, fdm_rate_hz=FDM_HZ) for hz in (100, 50)}
    trim = plants[100].trim(dc.airspeed_fps, dc.altitude_ft)
    ref = ReferenceSchedule(trim, [StepCommand("U", 5.0, 10.0)])
    n_fdm = int(round(SECONDS * FDM_HZ))
    walls: dict[str, list[float]] = {"bare": [], "reset": [], "loop_100": [], "loop_50": []}

    def bare() -> None:
        """The yardstick: the trimmed FDM the loop starts from, stepped at 200 Hz and nothing else."""
        plant = plants[100]
        plant.reset(trim, trim.state)
        fdm = plant._fdm
        assert fdm.get_delta_t() == 1.0 / FDM_HZ and fdm.get_sim_time() == 0.0
        t0 = time.perf_counter()
        for _ in range(n_fdm):
            fdm.run()
        walls["bare"].append(time.perf_counter() - t0)
        assert abs(fdm.get_sim_time() - SECONDS) < 1e-6  # it flew the whole time, not held

    def loop(hz: int):
        dt = 1.0 / hz
        sc = parse_scenario({"name": "bench", "aircraft": "c172p", "plant": "jsbsim", "duration_s": SECONDS,
                             "dt_s": dt, "jsbsim": {"fdm_rate_hz": FDM_HZ},
                             "trim": {"airspeed_fps": dc.airspeed_fps, "altitude_ft": dc.altitude_ft},
                             "controllers": ["snac_ndi+abc"]})
        settings = controller_settings(sc, aircraft)

        def go() -> None:
            t0 = time.perf_counter()
            r = simulate(plants[hz], registry.build("snac_ndi+abc", settings), model, trim, trim.state, ref,
                         SECONDS, dt)
            walls[f"loop_{hz}"].append(time.perf_counter() - t0)
            assert r.status == "ok" and abs(plants[hz]._fdm.get_sim_time() - SECONDS) < 1e-6, r.reason
        return go

    runs = [bare, lambda: walls["reset"].append(best(lambda: plants[100].reset(trim, trim.state), 1)),
            loop(100), loop(50)]
    for fn in runs[2:]:
        fn()  # warm: the thrust map, the compiled kernels
    for _ in range(repeat):
        for fn in runs:
            fn()
    for p in plants.values():
        p.close()
    return {k: min(v) for k, v in walls.items()}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-jsbsim", action="store_true")
    ap.add_argument("--no-campaign", action="store_true")
    ap.add_argument("--jsbsim-only", action="store_true", help="item 3 alone")
    a = ap.parse_args(argv)
    print(f"{SECONDS:g} s simulated at dt {DT} s; best of {a.repeat}; {os.cpu_count()} cores")
    singles = {} if a.jsbsim_only else single_runs(a.repeat)
    for entry, (t_run, t_core) in singles.items():
        r = t_run / t_core
        print(f"1. single analytic run {entry:13s}: in-process {1e3 * t_run:7.2f} ms, compiled loop "
              f"{1e3 * t_core:6.2f} ms: ratio {r:5.2f} (target <= 2): {'met' if r <= 2 else 'NOT met'}")
    if not (a.no_campaign or a.jsbsim_only):
        with tempfile.TemporaryDirectory() as tmp:
            wall = campaign(a.samples, a.workers, Path(tmp))
        yard = singles["snac_ndi+abc"][1] * a.samples
        scaled = wall * 1000 / a.samples
        print(f"2. harness campaign, {a.samples} x {SECONDS:g} s SNAC-NDI+ABC, {a.workers} workers, with writing: "
              f"{wall:.1f} s; one compiled run x {a.samples}: {yard:.2f} s: ratio {wall / yard:.1f} "
              f"(target: under 10 s for 1000: {'met' if scaled < 10 else 'NOT met'}, {scaled:.1f} s per 1000)")
    if not a.no_jsbsim:
        j = jsbsim(a.repeat)
        for hz, target in ((100, 0.5), (50, 0.65)):
            t_loop = j[f"loop_{hz}"]
            r, r_step = j["bare"] / t_loop, j["bare"] / (t_loop - j["reset"])
            moon = ", moonshot 0.8" if hz == 100 else ""
            print(f"3. JSBSim SNAC-NDI+ABC, control {hz} Hz, FDM {FDM_HZ:g} Hz: {t_loop:.3f} s; bare fdm.run() "
                  f"{FDM_HZ:g} Hz {j['bare']:.3f} s: ratio {r:.2f} (target >= {target}{moon}): "
                  f"{'met' if r >= target else 'NOT met'}; the stepping alone (less a reset, "
                  f"{1e3 * j['reset']:.1f} ms): {r_step:.2f}")

if __name__ == "__main__":
    main()
