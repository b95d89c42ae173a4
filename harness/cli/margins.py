"""``harness margins SCENARIO [--plant P] [--at T] [--out DIR]``: the stability margins of every controller of a
scenario, loop at a time (:mod:`harness.analysis`).

For each controller the closed loop is linearised with the adaptation frozen (about the trim, or about the
run's state at ``--at`` seconds, the scenario then flown first) and broken at the elevator and throttle
commands and at the sensed theta and U. It prints the classical margins (gain, phase, both crossovers, the
delay margin) and the disk margins, and writes into DIR (default ``runs/NAME_margins``), all-or-nothing as
``harness run`` does (:mod:`harness.report.output`): ``margins.json``, and per controller and break point a
Bode plot (``bode_CONTROLLER_BREAK.png``, python-control's, margins marked) and a Nichols plot
(``nichols_CONTROLLER_BREAK.png``, the -180 deg / 0 dB point and the two margins marked).

Exit 0 when every controller's elevator and throttle loops meet the default margins (6 dB, 45 deg,
:mod:`harness.judge.verdicts`) with the closed loop stable, 1 when one does not or a controller could not be
linearised (its line says why), 2 for bad input.
"""
from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

__all__ = ["BREAKS", "cmd_margins", "register_cli"]

#: the break points analysed, in printing order
BREAKS = ("elevator", "throttle", "theta", "U")


def register_cli(sub) -> None:
    """Add ``harness margins`` to the command line (harness/cli/main.py's PLUGINS)."""
    from harness import plants

    m = sub.add_parser("margins", help="stability margins of each controller, loop at a time, with Bode and "
                                       "Nichols plots")
    m.add_argument("scenario", help="scenario YAML file (or a shipped case's name)")
    m.add_argument("--plant", choices=plants.names(), help="override the scenario's plant")
    m.add_argument("--at", type=float, metavar="T", help="linearise about the flown run's state, gains and weights "
                                                         "at T s (default: the scenario's analysis.at_s, else trim)")
    m.add_argument("--out", help="output directory (default runs/<scenario name>_margins)")
    m.set_defaults(func=cmd_margins)


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def cmd_margins(args: argparse.Namespace) -> int:
    """``harness margins``: linearise, print, plot; returns the exit code (module docstring)."""
    from harness.errors import UserError
    from harness.progress import progress_bar
    from harness.report.output import StagedOutput, atomic_dir, strict_json
    from harness.run import check_critics
    from harness.scenario import load_scenario

    sc = load_scenario(args.scenario)
    plant = args.plant or sc.plant
    at = args.at if args.at is not None else sc.analysis.at_s
    if at is not None and not (math.isfinite(at) and 0.0 <= at <= sc.duration_s):
        raise UserError(f"--at {at:g}: a time of the run, 0 to {sc.duration_s:g} s")
    out = Path(args.out) if args.out else Path("runs") / f"{sc.name}_margins"
    check_critics(sc, plant)
    target = StagedOutput(out)  # checked and locked before anything is computed
    doc, systems, ok = analyse(sc, plant, at, show_progress=True)
    with atomic_dir(target) as tmp:
        (tmp / "margins.json").write_text(strict_json(doc), encoding="utf-8")
        with progress_bar(sum(len(loops) for loops in systems.values()), f"{sc.name} margins: Bode and Nichols plots",
                          unit="loop") as bar:
            for name, loops in systems.items():
                write_plots(loops, doc["controllers"][name]["loops"], name, tmp, progress=bar.update)
    print(f"{sc.name}: {plant} plant, linearised about "
          f"{'the trim' if at is None else f'the run at {at:g} s'}, adaptation frozen, sample-and-hold "
          f"{sc.dt_s / 2:g} s at the inputs")
    rows = [("controller", "loop", "GM dB", "PM deg", "w_gc rad/s", "w_pc rad/s", "delay s", "disk GM dB",
             "disk PM deg")]
    for name, entry in doc["controllers"].items():
        if "loops" not in entry:
            rows.append((name, "-", "not linearisable: " + entry["skipped"], "", "", "", "", "", ""))
            continue
        for b, m in entry["loops"].items():
            rows.append((name, b, _fmt(m["gain_margin_db"], ".2f"), _fmt(m["phase_margin_deg"], ".1f"),
                         _fmt(m["gain_crossover_rad_s"], ".3g"), _fmt(m["phase_crossover_rad_s"], ".3g"),
                         _fmt(m["delay_margin_s"], ".3g"), _fmt(m["disk_gain_margin_db"], ".2f"),
                         _fmt(m["disk_phase_margin_deg"], ".1f")))
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    for r in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip())
    for name, entry in doc["controllers"].items():
        if "closed_loop_stable" in entry and not entry["closed_loop_stable"]:
            print(f"{name}: the linearised closed loop is unstable (largest pole real part "
                  f"{entry['largest_pole_real_1_s']:.3g} 1/s)")
    print(f"results: {out}/")
    return 0 if ok else 1


def analyse(sc, plant: str, at: float | None, show_progress: bool = False) -> tuple[dict, dict, bool]:
    """Every controller's loops (:data:`BREAKS`): the document of ``margins.json``, each linearised
    controller's loops as python-control systems (by break point), and whether every elevator and throttle
    loop meets the default criteria with the closed loop stable. ``show_progress``: bars of the flight (with
    ``at``) and of the linearisations on stderr."""
    from harness.judge.verdicts import default_criteria
    from harness.progress import progress_bar
    from harness.run import run_scenario

    runs = {}
    if at is not None:  # fly once, the analysis off, and linearise each run at ``at``
        flown = sc.model_copy(update={"analysis": sc.analysis.model_copy(update={"margins": False})})
        with progress_bar(len(sc.controllers) * int(round(sc.duration_s / sc.dt_s)), f"{sc.name} ({plant})",
                          enabled=show_progress) as flying:
            runs = {r.controller: r for r in run_scenario(flown, plant, flying.update).runs}
    criteria = default_criteria()
    doc: dict = {"scenario": sc.name, "plant": plant, "at_s": at, "sample_hold_delay_s": sc.dt_s / 2,
                 "controllers": {}}
    ok = True
    all_systems: dict[str, dict] = {}
    with progress_bar(len(sc.controllers), f"{sc.name} margins: linearising", "controller",
                      enabled=show_progress) as linearised:
        for name in sc.controllers:
            doc["controllers"][name], systems, passed = _controller_margins(sc, name, plant, at, runs.get(name),
                                                                            criteria)
            ok = ok and passed
            if systems is not None:
                all_systems[name] = systems
            linearised.update(1)
    return doc, all_systems, ok


def _controller_margins(sc, name: str, plant: str, at: float | None, run, criteria) -> tuple[dict, dict | None, bool]:
    """One controller of :func:`analyse`: its ``margins.json`` entry, its loops (None if not linearisable)
    and whether its elevator and throttle loops meet ``criteria`` with the closed loop stable."""
    from harness.analysis.linear import linearise_loop
    from harness.analysis.margins import loop_margins

    try:
        if run is not None and run.status != "ok" and float(run.t[-1]) < at:
            raise ValueError(f"the run {run.status} at {run.t[-1]:.2f} s, before {at:g} s: {run.reason}")
        cl = linearise_loop(sc, name, plant, at_s=at, result=run)
        systems = {b: cl.loop(b) for b in BREAKS}
        margins = {b: loop_margins(L) for b, L in systems.items()}
        poles = cl.eigenvalues()
    except Exception as exc:  # a controller without a linearisable form
        return {"skipped": f"{type(exc).__name__}: {exc}"}, None, False
    stable = bool(poles.real.max() < 0)
    ok = stable
    for b in ("elevator", "throttle"):
        for kind, f in (("gain_db", "gain_margin_db"), ("phase_deg", "phase_margin_deg")):
            c = criteria.get(f"margin_{b}_{kind}")
            if c is not None and not c.evaluate(getattr(margins[b], f))["passed"]:
                ok = False
    entry = {"closed_loop_stable": stable, "largest_pole_real_1_s": float(poles.real.max()),
             "linearised_at": cl.point or None, "loops": {b: m.as_dict() for b, m in margins.items()}}
    return entry, systems, ok


def write_plots(systems: dict, loops: dict, name: str, directory: Path,
                progress: Callable[[int], object] | None = None) -> None:
    """Bode and Nichols plots of each loop of one controller, margins marked, into ``directory``;
    ``progress(1)`` after each loop's pair."""
    import matplotlib

    matplotlib.use("Agg")
    import control
    import matplotlib.pyplot as plt
    import numpy as np


    omega = np.logspace(-3, 3, 600)
    for b, L in systems.items():
        m = loops[b]
        stem = f"{name}_{b}".replace("+", "_plus_")
        cplt = control.bode_plot(L, omega, display_margins=True, title=f"{name}: loop broken at {b}")
        fig = cplt.figure
        fig.set_size_inches(8, 6)
        fig.savefig(directory / f"bode_{stem}.png", dpi=100)
        plt.close(fig)
        resp = control.frequency_response(L, omega)
        mag, phase_deg = np.squeeze(resp.magnitude), np.degrees(np.unwrap(np.squeeze(resp.phase)))
        # the phase on the branch through (-360, 0] deg where the gain is nearest 0 dB, as a Nichols chart shows it
        ref = phase_deg[np.argmin(np.abs(np.log(np.maximum(mag, 1e-300))))]
        phase_deg = phase_deg - 360.0 * np.ceil(ref / 360.0)
        fig, ax = plt.subplots(figsize=(7, 6))
        ax.plot(phase_deg, 20 * np.log10(mag), lw=1.5, label=f"L ({b})")
        ax.plot([-180.0], [0.0], "r+", ms=14, mew=2, label="-180 deg, 0 dB")
        gm, pm = m["gain_margin_db"], m["phase_margin_deg"]
        w_gc, w_pc = m.get("gain_crossover_rad_s"), m.get("phase_crossover_rad_s")
        lw = np.log(omega)

        def phase_at(w: float, lw=lw, phase_deg=phase_deg) -> float:  # the curve's own (unwrapped) phase there
            return float(np.interp(np.log(w), lw, phase_deg))

        if pm is not None and w_gc:
            x = phase_at(w_gc)
            ax.annotate("", xy=(x, 0.0), xytext=(x - pm, 0.0), arrowprops={"arrowstyle": "<->", "color": "C2"})
            ax.text(x - pm / 2, 1.0, f"PM {pm:.1f} deg", color="C2", ha="center")
        if gm is not None and w_pc:
            x = phase_at(w_pc)  # -180 deg on the curve's branch: -540, -900... when the phase wraps
            if abs(x + 180.0) > 1.0:
                ax.plot([x], [0.0], "r+", ms=14, mew=2)
            ax.annotate("", xy=(x, -gm), xytext=(x, 0.0), arrowprops={"arrowstyle": "<->", "color": "C3"})
            ax.text(x + 2.0, -gm / 2, f"GM {gm:.1f} dB at {w_pc:.3g} rad/s", color="C3")
        ax.set_xlabel("open-loop phase, deg")
        ax.set_ylabel("open-loop gain, dB")
        ax.set_title(f"{name}: Nichols chart, loop broken at {b}")
        ax.grid(True, alpha=0.4)
        ax.legend(loc="best")
        fig.tight_layout()
        fig.savefig(directory / f"nichols_{stem}.png", dpi=100)
        plt.close(fig)
        if progress is not None:
            progress(1)
