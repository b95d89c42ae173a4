"""The ``harness`` command line: ``run``, ``trim`` and the commands other modules add.

User mistakes (a bad scenario, an unknown aircraft, an impossible trim, an output
location the tool may not write) end with one line naming the cause and exit code 2,
before anything is flown. ``harness run`` writes its results whatever the verdicts
(harness/judge/verdicts.py) and exits with:

- 0 (``pass``): every run ended ok and passed its criteria;
- 1 (:data:`EXIT_RUN_FAILED`): a run diverged, failed or failed a criterion;
- 3 (:data:`EXIT_UNDETERMINED`): no run failed, but one is ``undetermined`` (a criterion that had to
  be judged could not be: no final window, a step watched less than its settling limit); the table
  says why. A scenario whose last event leaves no final window is warned about on stderr
  (``warning: FILE: ...``) before it flies.

SIGINT/SIGTERM end with 130/143 and one line (:mod:`harness.interrupt`); output closed early
by a reader (``| head``) ends quietly with 141.
"""
from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
from pathlib import Path

from harness.errors import UserError
from harness.interrupt import Interrupted, message, signals_raise
from harness.progress import progress_bar
from harness.report.output import WRITE_FAILURES, OutputError, StagedOutput, discard_pending

__all__ = ["ATMOSPHERE_FT", "EXIT_BROKEN_PIPE", "EXIT_RUN_FAILED", "EXIT_UNDETERMINED", "EXIT_USAGE", "PLUGINS",
           "USER_ERROR_CLASSES", "build_parser", "exit_code", "main", "print_table", "run_reason", "warn_final_window"]

EXIT_RUN_FAILED, EXIT_USAGE, EXIT_UNDETERMINED = 1, 2, 3
#: the commands other modules add, by name: (module, one-line help). The module's ``register_cli(subparsers)``
#: adds the subcommand; ``harness --help`` lists every command and a command imports only its own module
PLUGINS = {
    "train": ("harness.cli.train", "train the SNAC critic offline (torch)"),
    "fit-model": ("harness.cli.fit", "identify the analytic model's coefficients from JSBSim"),
    "reproduce": ("harness.studies.reproduce", "fly every paper case and write the reproduction report"),
    "fidelity": ("harness.studies.fidelity",
                 "compare the analytic plant with JSBSim, closed and open loop, with verdicts"),
    "regress": ("harness.studies.regress", "fly a regression suite against its stored baseline (JUnit, HTML)"),
    "campaign": ("harness.campaign.runner",
                 "fly a Monte Carlo or grid campaign of a scenario (process pool or dask)"),
    "falsify": ("harness.cli.falsify",
                "search a campaign's dispersion space for a failing case (CMA-ES, TPE, random, LHS) and shrink it"),
    "margins": ("harness.cli.margins",
                "stability margins of each controller, loop at a time, with Bode and Nichols plots"),
}


#: (module, class) of the user mistakes besides UserError, FileNotFoundError and OutputError; looked up only
#: in modules already imported (an exception of a module never imported cannot have been raised)
USER_ERROR_CLASSES = (("harness.scenario", "ScenarioError"), ("aircraft_models.aircraft", "AircraftDataError"),
                      ("aircraft_models.trim", "TrimError"), ("aircraft_models.plant", "PlantError"),
                      ("controllers.snac", "CriticArtifactError"))


def _is_user_error(exc: BaseException) -> bool:
    if isinstance(exc, (UserError, FileNotFoundError, OutputError)):
        return True
    return any(isinstance(exc, getattr(sys.modules[m], c)) for m, c in USER_ERROR_CLASSES if m in sys.modules)


def print_table(outcome) -> None:
    """One row per run: status, verdict, costs, final errors and, for a failing run, its first failing
    criterion, for an undetermined one why it is undetermined; then the reason of every run that did not
    end ok, and every criterion the scenario loosened."""
    from harness.judge.verdicts import loosened
    from harness.report.results import fmt as _fmt

    rows = [("controller", "status", "verdict", "Jperf", "paper", "J (Eq. 13)", "U err ft/s", "theta err deg",
             "first failing criterion, or why undetermined")]
    for r in outcome.runs:
        i = r.info
        rows.append((r.controller, r.status, r.verdict or "-", _fmt(i.get("jperf")),
                     _fmt(outcome.scenario.paper(r.controller, r.plant)[0]), _fmt(i.get("j_normalised")),
                     _fmt(i.get("final_U_error_fps")), _fmt(i.get("final_theta_error_deg")), run_reason(r)))
    widths = [max(len(row[c]) for row in rows) for c in range(len(rows[0]))]
    for row in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip())
    for r in outcome.runs:
        if r.status != "ok":
            print(f"{r.controller}: {r.status}: {r.reason}")
    for note in loosened(*(r.criteria for r in outcome.runs)):
        print(f"criterion set by the scenario: {note}")


def run_reason(r) -> str:
    """The table's last cell for a run: its first failing criterion (``+N more``), why it is
    ``undetermined``, or "" for a pass; then what the verdict reports without judging (a command without a
    steady state)."""
    from harness.judge.verdicts import COMMANDS, UNDETERMINED, describe_failure, failing

    bad = failing(r.criteria)
    notice = "command without a steady state (summary.json)" if COMMANDS in r.criteria else ""
    if bad:
        cell = describe_failure(bad[0], r.criteria[bad[0]]) + (f" (+{len(bad) - 1} more)" if len(bad) > 1 else "")
    elif r.verdict == UNDETERMINED:
        return getattr(r, "verdict_reason", "") or ""
    else:
        cell = ""
    return "; ".join(c for c in (cell, notice) if c)


def exit_code(runs) -> int:
    """``harness run``'s exit code for its runs (module docstring): 0 every run ``ok`` and ``pass``;
    1 one not ``ok``, failing or unjudged; else 3 one ``undetermined``."""
    from harness.judge.verdicts import PASS, UNDETERMINED

    if any(r.status != "ok" or r.verdict not in (PASS, UNDETERMINED) for r in runs):
        return EXIT_RUN_FAILED
    return EXIT_UNDETERMINED if any(r.verdict == UNDETERMINED for r in runs) else 0


def cmd_run(args: argparse.Namespace) -> int:
    """``harness run``: fly the scenario, write its results, print the table; returns the exit code."""
    from aircraft_models.trim import keep_on_disk

    was = keep_on_disk()  # its few analytic trims: a second run of the scenario imports no scipy.optimize
    try:
        return _run(args)
    finally:
        keep_on_disk(was)


def _run(args: argparse.Namespace) -> int:
    from harness.report.plotter import Plotter
    from harness.report.results import write_results
    from harness.run import check_critics, run_scenario
    from harness.scenario import load_scenario, resolve_scenario

    sc = load_scenario(args.scenario)
    out = Path(args.out) if args.out else Path("runs") / sc.name
    plant = args.plant or sc.plant
    check_critics(sc, plant)  # a bad critic is refused before anything flies or is written
    target = StagedOutput(out)  # checked (ours or new, writable) and locked before anything is flown
    warn_final_window(resolve_scenario(args.scenario), sc)  # the file read: a shipped case run by name too
    steps = len(sc.controllers) * int(round(sc.duration_s / sc.dt_s))
    # the figures are drawn on another core, matplotlib imported there during the flight (harness.report.plotter)
    plotter = None if args.no_plots else Plotter.start()
    try:
        with progress_bar(steps, f"{sc.name} ({plant})") as bar:
            outcome = run_scenario(sc, plant, progress=bar.update)
        write_results(outcome, target, plots=not args.no_plots, fmt=args.format, plotter=plotter)
    finally:
        if plotter is not None:
            plotter.close()
    print(f"{sc.name}: {plant} plant, {sc.duration_s:g} s at dt {sc.dt_s:g} s")
    print_table(outcome)
    print(f"results: {out}/")
    return exit_code(outcome.runs)


def warn_final_window(source: object, sc) -> None:
    """Print :func:`harness.scenario.final_window_warning` of ``sc`` to stderr as ``warning: SOURCE: ...``
    (nothing when its runs have a final window); the run still proceeds."""
    from harness.scenario import final_window_warning

    text = final_window_warning(sc)
    if text:
        print(f"warning: {source}: {text}", file=sys.stderr, flush=True)


#: the altitudes the atmosphere model covers (aircraft_models/atmosphere.py: ISA troposphere)
ATMOSPHERE_FT = (-2000.0, 36089.0)


def _trim_condition(V: float, h: float) -> None:
    for name, v in (("--airspeed", V), ("--altitude", h)):
        if not math.isfinite(v):
            raise UserError(f"trim: {name} {v} is not a finite number")
    if V <= 0:
        raise UserError(f"trim: --airspeed {V:g} ft/s must be positive")
    if not ATMOSPHERE_FT[0] <= h <= ATMOSPHERE_FT[1]:
        raise UserError(f"trim: --altitude {h:g} ft is outside the atmosphere model "
                        f"({ATMOSPHERE_FT[0]:g} to {ATMOSPHERE_FT[1]:g} ft, ISA troposphere)")


def cmd_trim(args: argparse.Namespace) -> int:
    """``harness trim``: print the level-flight trim; returns the exit code."""
    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.trim import TrimError

    aircraft = load_aircraft(args.aircraft)
    cond = aircraft.design_condition
    V = args.airspeed if args.airspeed is not None else cond.airspeed_fps
    h = args.altitude if args.altitude is not None else cond.altitude_ft
    _trim_condition(V, h)
    try:
        if args.plant != "analytic":  # the plant's own trim
            from harness.plants import make_plant

            plant = make_plant(args.plant, aircraft)
            try:
                tp = plant.trim(V, h)
            finally:
                plant.close()
            what = (f"trim of JSBSim's {getattr(plant, 'model', '')} FDM (jsbsim plant, the FDM that aircraft data "
                    f"{aircraft.name} flies on JSBSim)" if args.plant == "jsbsim"
                    else f"trim of {aircraft.name} ({args.plant} plant)")
        else:
            from aircraft_models.trim import trim_level_flight

            tp = trim_level_flight(aircraft, V, h)
            what = f"trim of {aircraft.name} (analytic plant)"
    except ValueError as exc:  # the atmosphere's own range check, should ours and its ever differ
        if isinstance(exc, TrimError):
            raise
        raise UserError(f"trim: {exc}") from None
    d = tp.as_dict()
    print(f"{what}, level flight at {V:g} ft/s TAS, {h:g} ft")
    units = {"airspeed_fps": "ft/s", "altitude_ft": "ft", "U_fps": "ft/s", "W_fps": "ft/s", "Q_dps": "deg/s",
             "theta_deg": "deg", "alpha_deg": "deg", "elevator_deg": "deg", "thrust_lbf": "lbf", "residual": ""}
    for k, u in units.items():
        print(f"  {k.rsplit('_', 1)[0] if u else k:<10} {d[k]:>12.6g} {u}")
    return 0


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with ``argv``, only the plugin of the command asked for is imported (the others are
    listed by name), without it every plugin registers."""
    from aircraft_models.aircraft import available_aircraft
    from harness import plants

    p = argparse.ArgumentParser(prog="harness", description="Validation harness for SNAC-aided NDI flight controllers")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="fly every controller of a scenario and write results")
    r.add_argument("scenario", help="scenario YAML file")
    r.add_argument("--out", help="results directory (default runs/<scenario name>)")
    r.add_argument("--plant", choices=plants.names(), help="override the scenario's plant")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    r.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="time-series file: timeseries.csv (default) or timeseries.parquet (faster to write and read)")
    r.set_defaults(func=cmd_run)
    t = sub.add_parser("trim", help="print the level-flight trim of an aircraft")
    t.add_argument("--aircraft", default="cessna182", help=f"one of {', '.join(available_aircraft())}, or a path")
    t.add_argument("--airspeed", type=float, help="true airspeed, ft/s (default: the aircraft's design condition)")
    t.add_argument("--altitude", type=float, help="altitude, ft")
    t.add_argument("--plant", choices=plants.names(), default=plants.DEFAULT_PLANT)
    t.set_defaults(func=cmd_trim)
    asked = next((a for a in argv if not a.startswith("-")), None) if argv is not None else None
    for command, (module, help_line) in PLUGINS.items():
        if argv is None or command == asked:
            importlib.import_module(module).register_cli(sub)
        else:
            sub.add_parser(command, help=help_line, add_help=False)
    return p


EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a writer whose reader left


def main(argv: list[str] | None = None) -> int:
    """The ``harness`` command line on ``argv`` (default ``sys.argv[1:]``); returns the exit code (module docstring)."""
    try:
        with signals_raise():
            try:
                argv = sys.argv[1:] if argv is None else argv
                args = build_parser(argv).parse_args(argv)
                _refuse_empty(argv, args)
                code = args.func(args)
                sys.stdout.flush()  # a closed pipe shows here, inside the handler, not at interpreter exit
                return code
            finally:
                discard_pending()  # a staged result not committed: removed, the old one stays
    except (Interrupted, KeyboardInterrupt) as exc:
        line, code = message(exc)
        print(line, file=sys.stderr)
        return code
    except BrokenPipeError:
        # the reader (``| head``) closed the pipe: nothing more to say; keep Python's final flush quiet
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except Exception as exc:
        if isinstance(exc, OSError) and exc.errno in WRITE_FAILURES:  # a full disk outside a staged result
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"harness: error: {where}cannot write: {exc.strerror or exc}", file=sys.stderr)
            return EXIT_USAGE
        if not _is_user_error(exc):
            raise
        print(f"harness: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _refuse_empty(argv: list[str], args: argparse.Namespace) -> None:
    """An empty string given for a path or name (``--out ""``) is a mistake, not a request for the default
    (which ``if args.out`` would silently take): refused naming the option (or the argument)."""
    for dest, value in vars(args).items():
        values = value if isinstance(value, list) else [value]
        if not any(isinstance(v, str) and not v.strip() for v in values):
            continue
        flag = "--" + dest.replace("_", "-")
        if any(a == flag or a.startswith(flag + "=") for a in argv):
            raise UserError(f"{flag}: an empty value; give a path or name (or leave the option out for its default)")
        raise UserError(f"{dest.upper()}: an empty value; give a path or name")


if __name__ == "__main__":
    sys.exit(main())
