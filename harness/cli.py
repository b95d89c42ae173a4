"""The ``harness`` command line: ``run``, ``trim`` and the commands other modules add.

User mistakes (a bad scenario, an unknown aircraft, an impossible trim) end with
one line naming the cause and exit code 2. ``harness run`` exits 0 only when every run
ended ok and passed its criteria (harness/verdicts.py); a run that diverged, failed or
failed a criterion still writes its results and exits 1.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from aircraft_models.aircraft import AircraftDataError, available_aircraft, load_aircraft
from aircraft_models.plant import PlantError
from aircraft_models.trim import TrimError

from .scenario import ScenarioError, load_scenario

EXIT_RUN_FAILED, EXIT_USAGE = 1, 2
#: modules that add their own subcommand through ``register_cli(subparsers)``
PLUGIN_MODULES = ("harness.train", "harness.fit", "harness.reproduce", "harness.fidelity",
                  "harness.regress", "harness.campaign")


class UserError(Exception):
    """A mistake in what the user asked for; printed as one line, exit code 2."""


USER_ERRORS = (UserError, ScenarioError, AircraftDataError, TrimError, PlantError, FileNotFoundError)


def progress_bar(total: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", delay=0.5, mininterval=0.5 if sys.stderr.isatty() else 5.0,
                file=sys.stderr, leave=False)


def print_table(outcome) -> None:
    """One row per run: status, verdict, costs, final errors and, for a failing run, its first failing
    criterion; then the reason of every run that did not end ok, and every criterion the scenario loosened."""
    from .results import fmt as _fmt
    from .verdicts import describe_failure, failing, loosened

    rows = [("controller", "status", "verdict", "Jperf", "paper", "J(Eq.13)", "U err ft/s", "theta err deg",
             "first failing criterion")]
    for r in outcome.runs:
        i = r.info
        bad = failing(r.criteria)
        rows.append((r.controller, r.status, r.verdict or "-", _fmt(i.get("jperf")),
                     _fmt(outcome.scenario.paper(r.controller, r.plant)[0]), _fmt(i.get("j_normalised")),
                     _fmt(i.get("final_U_error_fps")), _fmt(i.get("final_theta_error_deg")),
                     describe_failure(bad[0], r.criteria[bad[0]]) + (f" (+{len(bad) - 1} more)" if len(bad) > 1
                                                                     else "") if bad else ""))
    widths = [max(len(row[c]) for row in rows) for c in range(len(rows[0]))]
    for row in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip())
    for r in outcome.runs:
        if r.status != "ok":
            print(f"{r.controller}: {r.status}: {r.reason}")
    for note in loosened(*(r.criteria for r in outcome.runs)):
        print(f"criterion set by the scenario: {note}")


def cmd_run(args: argparse.Namespace) -> int:
    from .results import write_results
    from .run import run_scenario

    sc = load_scenario(args.scenario)
    out = Path(args.out) if args.out else Path("runs") / sc.name
    plant = args.plant or sc.plant
    steps = len(sc.controllers) * int(round(sc.duration_s / sc.dt_s))
    with progress_bar(steps, f"{sc.name} ({plant})") as bar:
        outcome = run_scenario(sc, plant, progress=bar.update)
    write_results(outcome, out, plots=not args.no_plots)
    print(f"{sc.name}: {plant} plant, {sc.duration_s:g} s at dt {sc.dt_s:g} s")
    print_table(outcome)
    print(f"results: {out}/")
    return 0 if all(r.status == "ok" and r.verdict == "pass" for r in outcome.runs) else EXIT_RUN_FAILED


def cmd_trim(args: argparse.Namespace) -> int:
    aircraft = load_aircraft(args.aircraft)
    cond = aircraft.design_condition
    V = args.airspeed if args.airspeed is not None else cond.airspeed_fps
    h = args.altitude if args.altitude is not None else cond.altitude_ft
    if args.plant == "jsbsim":
        from .run import make_plant

        plant = make_plant("jsbsim", aircraft)
        try:
            tp = plant.trim(V, h)
        finally:
            plant.close()
    else:
        from aircraft_models.trim import trim_level_flight

        tp = trim_level_flight(aircraft, V, h)
    d = tp.as_dict()
    print(f"trim of {aircraft.name} ({args.plant} plant), level flight at {V:g} ft/s TAS, {h:g} ft")
    units = {"airspeed_fps": "ft/s", "altitude_ft": "ft", "U_fps": "ft/s", "W_fps": "ft/s", "Q_dps": "deg/s",
             "theta_deg": "deg", "alpha_deg": "deg", "elevator_deg": "deg", "thrust_lbf": "lbf", "residual": ""}
    for k, u in units.items():
        print(f"  {k.rsplit('_', 1)[0] if u else k:<10} {d[k]:>12.6g} {u}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="harness", description="Validation harness for SNAC-aided NDI flight controllers")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="fly every controller of a scenario and write results")
    r.add_argument("scenario", help="scenario YAML file")
    r.add_argument("--out", help="results directory (default runs/<scenario name>)")
    r.add_argument("--plant", choices=("analytic", "jsbsim"), help="override the scenario's plant")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    r.set_defaults(func=cmd_run)
    t = sub.add_parser("trim", help="print the level-flight trim of an aircraft")
    t.add_argument("--aircraft", default="cessna182", help=f"one of {', '.join(available_aircraft())}, or a path")
    t.add_argument("--airspeed", type=float, help="true airspeed, ft/s (default: the aircraft's design condition)")
    t.add_argument("--altitude", type=float, help="altitude, ft")
    t.add_argument("--plant", choices=("analytic", "jsbsim"), default="analytic")
    t.set_defaults(func=cmd_trim)
    for name in PLUGIN_MODULES:
        importlib.import_module(name).register_cli(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except USER_ERRORS as exc:
        print(f"harness: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("harness: interrupted; nothing written for the unfinished scenario", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
