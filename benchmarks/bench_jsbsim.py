"""Closed-loop speed on JSBSim as a ratio to bare JSBSim stepping, measured in the same run.

    python3 benchmarks/bench_jsbsim.py [--seconds 45] [--repeat 3] [--aircraft c172p] [--fidelity]

Prints simulated seconds per wall-clock second ("x real time") for:

1. bare JSBSim: the trimmed c172p stepped with ``fdm.run()`` and nothing else, from the same
   trimmed state each timing (reset outside it), at the FDM step of 200 Hz (0.005 s) and at
   JSBSim's default 1/120 s;
2. the plant alone: :class:`JSBSimPlant` stepped at 0.01 s with the trim controls;
3. the harness: :func:`harness.loop.simulate.simulate` (its fresh trimmed FDM included) flying SNAC-NDI+ABC
   with the FDM at 200 Hz and control at 100 Hz and at 50 Hz (the fast loop, harness/loop/jsbloop.py), the
   same at 100 Hz through simulate's Python loop (``HARNESS_FAST_PATH=0``, the plant's and
   controllers' own ``step``/``update``), and NDI at 100 Hz;
4. the same harness loop on the analytic plant, for scale.

Ratios are to bare stepping at 200 Hz (issue 12's targets: SNAC-NDI+ABC at control 100 Hz no less
than 0.5, at 50 Hz no less than 0.65; ``benchmarks/bench_core.py`` item 3 measures the same). The best of
``--repeat`` timings is used for each. ``--fidelity`` first prints the mapping and failure figures quoted
in docs/jsbsim.md. Not collected by pytest.
"""
from __future__ import annotations

import argparse
import math
import os
import time

from _timing import best  # a sibling module: the scripts run as python benchmarks/X.py

from aircraft_models.aircraft import available_aircraft, load_aircraft
from aircraft_models.analytic import AnalyticPlant
from aircraft_models.failures import PlantFaults
from aircraft_models.jsbsim.plant import JSBSimPlant
from aircraft_models.states import Controls
from controllers import registry
from harness.loop.simulate import ReferenceSchedule, StepCommand, simulate
from harness.run import controller_model

DT = 0.01
FDM_HZ = 200.0
BASE = "bare JSBSim, fdm.run() only, FDM 200 Hz"
AT_100 = "harness: SNAC-NDI + ABC, control 100 Hz, FDM 200 Hz"
AT_50 = "harness: SNAC-NDI + ABC, control 50 Hz, FDM 200 Hz"


def bare(plant: JSBSimPlant, trim, fdm_dt: float, seconds: float, repeat: int) -> float:
    """Best wall time of ``fdm.run()`` alone over ``seconds``, each timing from the freshly reset trimmed FDM."""
    walls = []
    n = int(round(seconds / fdm_dt))
    for _ in range(repeat):
        plant.reset(trim, trim.state)
        fdm = plant._fdm  # the trimmed instance, stepped directly
        fdm.set_dt(fdm_dt)
        run = fdm.run
        t0 = time.perf_counter()
        for _ in range(n):
            run()
        walls.append(time.perf_counter() - t0)
        assert abs(fdm.get_sim_time() - seconds) < 1e-6  # it flew the whole time
    return min(walls)


def fidelity() -> None:
    """The adapter's measured figures: trim, elevator and thrust reproduction, failure factors."""
    import jsbsim

    p = JSBSimPlant()
    print("fidelity (c172p, 1000 ft unless stated)")
    worst = 0.0
    for V, h in ((168.9, 1000.0), (140.0, 3000.0), (200.0, 500.0)):
        tp = p.trim(V, h)
        f = jsbsim.FGFDMExec(None)
        f.load_model("c172p")
        f["ic/h-sl-ft"], f["ic/vt-fps"], f["ic/gamma-deg"] = h, V, 0.0
        f.run_ic()
        f["propulsion/set-running"] = -1
        f["simulation/do_simple_trim"] = 1
        bare_vals = (f["velocities/u-fps"], f["velocities/w-fps"], f["velocities/q-rad_sec"], f["attitude/theta-rad"],
                     f["fcs/elevator-pos-rad"], f["propulsion/engine/thrust-lbs"])
        worst = max(worst, max(abs(a - b) for a, b in zip((*tp.state, *tp.controls), bare_vals)))
    print(f"  trim vs JSBSim's own trim (3 conditions): largest difference {worst:.3g}")
    tp = p.trim(168.9, 1000.0)
    err = 0.0
    for de in (-25.0, -10.0, -1.0, 0.0, 1.0, 4.0, 12.0, 22.0):
        p.reset(tp, tp.state)
        got = p.step(Controls(math.radians(de), tp.controls.thrust), DT).observation.controls.elevator
        err = max(err, abs(math.degrees(got) - de))
    print(f"  elevator: surface - command, largest over -25..22 deg: {err:.2g} deg")
    tmap = p.thrust_map(1000.0)
    rows = []
    for V in (140.0, 150.0, 160.0, 170.0, 180.0, 190.0, 200.0):
        f = p.trimmed_fdm(V, 1000.0)  # JSBSim's trim: its throttle and thrust
        T = f["propulsion/engine/thrust-lbs"]
        rows.append(100 * (tmap.thrust_at(f["fcs/throttle-cmd-norm"], f["velocities/u-fps"]) / T - 1))
    print(f"  thrust map at JSBSim's trims 140..200 ft/s: errors {', '.join(f'{e:+.2f}' for e in rows)} %")
    errs = []
    for V in (140.0, 170.0, 200.0):
        t = p.trim(V, 1000.0)
        for dT in (-60.0, 60.0):
            T = t.controls.thrust + dT
            p.reset(t, t.state)
            for _ in range(600):
                obs = p.step(Controls(t.controls.elevator, T), DT).observation
            errs.append(100 * (obs.controls.thrust / T - 1))
    print(f"  thrust: steady thrust 6 s after a command of trim +/- 60 lbf at 140/170/200 ft/s: "
          f"errors {', '.join(f'{e:+.2f}' for e in errs)} %")
    p.reset(tp, tp.state)
    for _ in range(500):
        obs = p.step(tp.controls, DT).observation
    print(f"  held trim, 5 s: dU {obs.state.U - tp.state.U:+.4f} ft/s, dtheta "
          f"{math.degrees(obs.state.theta - tp.state.theta):+.4f} deg, "
          f"thrust {obs.controls.thrust - tp.controls.thrust:+.3f} lbf")
    p.reset(tp, tp.state)
    p.step(tp.controls, DT)
    p.set_faults(PlantFaults(thrust_scale=0.66))
    p.step(tp.controls, DT)
    f = p._fdm
    print(f"  thrust_scale 0.66: net/engine thrust in the FDM "
          f"{(f['forces/fbx-prop-lbs'] + f['forces/fbx-external-lbs']) / f['forces/fbx-prop-lbs']:.6f}")
    moments = {}
    for k in (1.0, 0.5):
        p.reset(tp, tp.state)
        p.set_faults(PlantFaults(elevator_scale=k))
        p._fdm["ident/alphadot-scale"] = 0.0
        m = []
        for de in (0.0, math.radians(5.0)):
            p._fdm["fcs/elevator-cmd-norm"] = p.chain.norm(de) - p._pitch_trim
            p._fdm.run_ic()
            m.append(p._fdm["moments/m-aero-lbsft"])
        moments[k] = m[1] - m[0]
    print(f"  elevator_scale 0.5: elevator's pitching moment (5 deg) ratio {moments[0.5] / moments[1.0]:.5f}")
    slopes = {}
    for k in (1.0, 0.5):
        p.reset(tp, tp.state)
        p.set_faults(PlantFaults(cm_alpha_scale=k))
        f = p._fdm
        f["ident/alphadot-scale"] = 0.0  # static slope: alpha-dot terms off
        vals = []
        for da in (-0.01, 0.01):
            a = tp.alpha + da
            f["ic/u-fps"], f["ic/w-fps"] = tp.airspeed_fps * math.cos(a), tp.airspeed_fps * math.sin(a)
            f.run_ic()
            vals.append(f["moments/m-aero-lbsft"] / (f["aero/qbar-psf"] * 174.0 * 4.9))
        slopes[k] = (vals[1] - vals[0]) / 0.02
    print(f"  cm_alpha_true 0.5: static Cm_alpha about the cg {slopes[1.0]:.4f} -> {slopes[0.5]:.4f} /rad "
          f"(ratio {slopes[0.5] / slopes[1.0]:.5f}; of it the cg-arm part {p.cm_alpha_arm(168.9, 1000.0):.4f})")
    p.close()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=45.0, help="simulated seconds per timing")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--aircraft", default="c172p" if "c172p" in available_aircraft() else "cessna182",
                    help="the controllers' aircraft data (its jsbsim_model picks the FDM)")
    ap.add_argument("--fidelity", action="store_true", help="print the mapping and failure figures first")
    a = ap.parse_args(argv)
    if a.fidelity:
        fidelity()
    aircraft = load_aircraft(a.aircraft)
    plant = JSBSimPlant.for_model(aircraft, fdm_rate_hz=FDM_HZ)
    trim = plant.trim(aircraft.design_condition.airspeed_fps, aircraft.design_condition.altitude_ft)
    plant.reset(trim, trim.state)  # builds the thrust map once, outside the timings
    S = a.seconds

    rates: dict[str, float] = {}
    for label, h in ((BASE, 1.0 / FDM_HZ), ("bare JSBSim, FDM step 1/120 s", 1 / 120)):
        rates[label] = S / bare(plant, trim, h, S, a.repeat)

    def plant_only():
        plant.reset(trim, trim.state)
        for _ in range(int(round(S / DT))):
            plant.step(trim.controls, DT)
    rates["plant alone (no controller), dt 0.01 s"] = S / best(plant_only, a.repeat)

    model = controller_model(aircraft, aircraft.design_condition.airspeed_fps, aircraft.design_condition.altitude_ft)
    ref = ReferenceSchedule(trim, [StepCommand("U", 5.0, 10.0)])

    from harness.loop.simulate import FAST_PATH_ENV
    from harness.run import controller_settings
    from harness.scenario import parse_scenario

    sc = parse_scenario({"name": "bench", "aircraft": "cessna182", "trim": {"airspeed_fps": 1.0, "altitude_ft": 0.0},
                         "duration_s": S, "controllers": ["ndi"]})
    settings = controller_settings(sc, aircraft)

    def closed_loop(p, entry="ndi", dt=DT):
        def go():
            r = simulate(p, registry.build(entry, settings), model, trim, trim.state, ref, S, dt)
            go.status = r.status
        return go

    target = closed_loop(plant, "snac_ndi+abc")
    rates[AT_100] = S / best(target, a.repeat)
    rates[AT_50] = S / best(closed_loop(plant, "snac_ndi+abc", 2 * DT), a.repeat)
    os.environ[FAST_PATH_ENV] = "0"
    try:
        rates["  same, control 100 Hz, simulate's Python loop"] = S / best(target, a.repeat)
    finally:
        del os.environ[FAST_PATH_ENV]
    jsb_loop = closed_loop(plant)
    rates["harness: NDI on JSBSim, control 100 Hz"] = S / best(jsb_loop, a.repeat)
    analytic = AnalyticPlant(aircraft)
    an_trim = analytic.trim(aircraft.design_condition.airspeed_fps, aircraft.design_condition.altitude_ft)
    an_ref = ReferenceSchedule(an_trim, [StepCommand("U", 5.0, 10.0)])

    def analytic_loop():
        simulate(analytic, registry.build("ndi", settings), model, an_trim, an_trim.state, an_ref, S, DT)
    rates["harness: NDI on the analytic plant, dt 0.01 s"] = S / best(analytic_loop, a.repeat)
    plant.close()

    base = rates[BASE]
    print(f"aircraft data {aircraft.name} on JSBSim {plant.model}; {S:g} s simulated, best of {a.repeat}")
    print(f"{'':52} {'x real time':>12} {'ratio to bare (200 Hz)':>23}")
    for label, r in rates.items():
        print(f"{label:52} {r:12.0f} {r / base:23.2f}")
    print(f"closed-loop run status: NDI {getattr(jsb_loop, 'status', '?')}, "
          f"SNAC-NDI + ABC {getattr(target, 'status', '?')}")
    for label, goal in ((AT_100, 0.5), (AT_50, 0.65)):
        r = rates[label] / base
        print(f"{label.split(', ', 1)[1]}: harness / bare stepping = {r:.2f} (target >= {goal}): "
              f"{'met' if r >= goal else 'NOT met'}")

if __name__ == "__main__":
    main()
