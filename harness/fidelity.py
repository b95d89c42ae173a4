"""``harness fidelity``: one scenario, the same controllers and model, on the analytic plant and on
JSBSim, and where the two plants' responses part.

The analytic plant flies the controllers' own model of the JSBSim aircraft (the scenario's
``jsbsim_aircraft``, identified by ``harness fit-model``), so every difference in the report is
what the 3-DOF model leaves out of the FDM: engine dynamics, propeller effects, lateral coupling.
"""
from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from .compare import REGRESSION_TOLERANCE, compare_traces
from .output import StagedOutput, atomic_dir, strict_json
from .results import timeseries, versions
from .results import fmt as _fmt
from .run import ScenarioOutcome, run_scenario
from .scenario import CostReference, Scenario, load_scenario


def fly_both(sc: Scenario, progress=None) -> tuple[ScenarioOutcome, ScenarioOutcome]:
    # the analytic plant flies the JSBSim aircraft's model; the paper's absolute cost reference is not for it
    as_model = sc.model_copy(update={"aircraft": sc.jsbsim_aircraft, "cost_reference": CostReference()})
    analytic = run_scenario(as_model, "analytic", progress)
    jsbsim = run_scenario(sc, "jsbsim", progress)
    return analytic, jsbsim


def fidelity_rows(analytic: ScenarioOutcome, jsbsim: ScenarioOutcome) -> list[dict]:
    diffs = compare_traces(timeseries(analytic), timeseries(jsbsim), dict.fromkeys(REGRESSION_TOLERANCE, 0.0))
    rows = []
    for a, j in zip(analytic.runs, jsbsim.runs):
        worst = {d.channel: d for d in diffs if d.controller == a.controller}
        rows.append({
            "controller": a.controller, "status_analytic": a.status, "status_jsbsim": j.status,
            "jperf_analytic": a.info.get("jperf"), "jperf_jsbsim": j.info.get("jperf"),
            "worst": {ch: {"t_s": d.t_s, "jsbsim_minus_analytic": d.delta} for ch, d in worst.items()},
        })
    return rows


def markdown(sc: Scenario, rows: list[dict]) -> str:
    chans = list(REGRESSION_TOLERANCE)
    lines = [f"# Plant fidelity: {sc.name}", "", sc.description, "",
             f"The controllers model the aircraft with `{sc.jsbsim_aircraft}`; the analytic plant flies that model, "
             "JSBSim flies its FDM. Largest difference JSBSim minus analytic over the run, and when:", "",
             "| controller | Jperf analytic | Jperf JSBSim | " + " | ".join(chans) + " |",
             "|---|---|---|" + "---|" * len(chans)]
    for r in rows:
        cells = [f"{_fmt(r['worst'][c]['jsbsim_minus_analytic'])} at {r['worst'][c]['t_s']:.1f} s"
                 if c in r["worst"] else "-" for c in chans]
        lines.append(f"| {r['controller']} | {_fmt(r['jperf_analytic'])} | {_fmt(r['jperf_jsbsim'])} | "
                     + " | ".join(cells) + " |")
    lines += ["", "![states](states.png)", "![controls](controls.png)", ""]
    return "\n".join(lines)


def write_fidelity(sc: Scenario, analytic: ScenarioOutcome, jsbsim: ScenarioOutcome,
                   out_dir: "Path | StagedOutput") -> list[dict]:
    from .plots import plot_outcome

    rows = fidelity_rows(analytic, jsbsim)
    with atomic_dir(out_dir) as tmp:
        (tmp / "fidelity.json").write_text(strict_json({"scenario": sc.name, "rows": rows, "versions": versions()}))
        (tmp / "fidelity.md").write_text(markdown(sc, rows))
        overlay = [replace(r, controller=f"{r.controller} ({r.plant})") for o in (analytic, jsbsim) for r in o.runs]
        plot_outcome(ScenarioOutcome(sc, jsbsim.plant_trim, jsbsim.desired, overlay), tmp)
    return rows


def cmd_fidelity(args: argparse.Namespace) -> int:
    from .cli import progress_bar

    sc = load_scenario(args.scenario)
    out = Path(args.out) if args.out else Path("runs") / f"{sc.name}_fidelity"
    target = StagedOutput(out)  # checked and locked before anything is flown
    with progress_bar(2 * len(sc.controllers) * int(round(sc.duration_s / sc.dt_s)), f"{sc.name} fidelity") as bar:
        analytic, jsbsim = fly_both(sc, bar.update)
    rows = write_fidelity(sc, analytic, jsbsim, target)
    for r in rows:
        worst = ", ".join(f"{c} {_fmt(w['jsbsim_minus_analytic'])}" for c, w in r["worst"].items())
        print(f"{r['controller']:<20} Jperf analytic {_fmt(r['jperf_analytic']):>10}  JSBSim {_fmt(r['jperf_jsbsim']):>10}"
              f"   worst JSBSim - analytic: {worst}")
    print(f"report: {out}/fidelity.md")
    return 0 if all(r["status_analytic"] == r["status_jsbsim"] == "ok" for r in rows) else 1


def register_cli(sub) -> None:
    p = sub.add_parser("fidelity", help="fly a scenario on the analytic plant and on JSBSim and compare")
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--out", help="report directory (default runs/<scenario name>_fidelity)")
    p.set_defaults(func=cmd_fidelity)
