"""``harness fidelity``: is the analytic model good enough to design on? Two answers with verdicts.

**Closed loop** (``harness fidelity SCENARIO``): the scenario's controllers, with the same model,
fly the analytic plant and JSBSim. The analytic plant flies the controllers' own model of the
JSBSim aircraft (the scenario's ``jsbsim_aircraft``, identified by ``harness fit-model``), so
every difference is what the 3-DOF model leaves out of the FDM: engine dynamics, propeller
effects, lateral coupling. Per controller and channel (states, controls, and the controllers'
internals: gains, adaptive weights) the report gives the RMS and the largest difference
JSBSim minus analytic, when it occurs, and a verdict against :data:`CHANNEL_TOLERANCE`.

**Open loop** (``harness fidelity --model c172p``, and a section of every scenario report):
at every point of the grid :data:`ENVELOPE` (airspeed x altitude; ``--airspeeds`` / ``--altitudes``
override it) the fitted model and JSBSim are trimmed and linearised
(:mod:`aircraft_models.linearise`); trim thrust, alpha and elevator and the short-period and
phugoid frequency and damping are set side by side against :data:`OPEN_LOOP_TOLERANCE` (issue 22's
targets). The report shows the envelope map (:mod:`harness.studies.envelope_map`: each quantity's
error in tolerances over the grid, and the verdict at every point), a compact table with a row per
grid point, and, collapsed, one table per case saying what each row verifies (after NASA's NESC
check cases). A point where either plant cannot trim is a failing case with the reason.

Tolerance defaults (closed loop, per channel: largest |difference| and RMS difference, channel
units, :data:`CHANNEL_TOLERANCE`) are overridden by the scenario's ``fidelity_tolerance``
(channel -> ``{max, rms}``, where the scenario schema carries it), then by
``--tolerance CHANNEL=MAX[/RMS]``, also for an internal channel (internals are reported but not
judged unless given one). The exit code follows the overall
verdict: 0 pass, 1 fail, 2 bad input.

Each run's own verdict (harness/judge/verdicts.py) is shown beside its cost: ``pass``, ``fail`` with
the criteria it failed, or ``undetermined`` with why (no final window, a step watched too briefly);
it is the run's, not the plants' agreement, and does not enter the fidelity verdict.
"""
from __future__ import annotations

import argparse
import math
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.judge.verdicts import UNDETERMINED, VERDICTS
from harness.loop.simulate import RunResult
from harness.provenance import versions
from harness.report.htmlpage import esc, figure_png, img, md_table, page, table
from harness.report.output import StagedOutput, atomic_dir, strict_json
from harness.report.plots import (
    empty_signals,
    in_panel_order,
    pitch_rate_feedback,
    telemetry_label,
    telemetry_quantity,
)
from harness.report.results import fmt as _fmt
from harness.run import ScenarioOutcome, run_scenario
from harness.scenario import CostReference, Scenario, load_scenario
from harness.studies.doublets import DOUBLET_FLOOR, DOUBLETS, doublet_cases, doublets_figure
from harness.studies.doublets import POINTS as DOUBLET_POINTS
from harness.studies.envelope_map import QUANTITY_LABEL, envelope_map_figure, grid_of, summary_table

__all__ = ["CHANNEL_TOLERANCE", "CONTROL_CHANNELS", "ChannelDiff", "ENVELOPE", "OPEN_LOOP_TOLERANCE", "STATE_CHANNELS",
           "UNITS", "channel_diffs", "channel_unit", "closed_loop_rows", "fly_both", "open_loop_cases", "parse_grid",
           "parse_tolerances", "scenario_tolerances", "tolerance_text", "write_report"]

#: closed-loop tolerances, JSBSim minus analytic: (largest |difference|, RMS difference), channel units
CHANNEL_TOLERANCE: dict[str, tuple[float, float]] = {
    "U_fps": (2.0, 1.0), "W_fps": (1.0, 0.5), "Q_dps": (1.0, 0.3), "theta_deg": (0.5, 0.25),
    "elevator_deg": (1.0, 0.5), "thrust_lbf": (25.0, 10.0),
}
STATE_CHANNELS = ("U_fps", "W_fps", "Q_dps", "theta_deg")
CONTROL_CHANNELS = ("elevator_deg", "thrust_lbf")
UNITS = {"U_fps": "ft/s", "W_fps": "ft/s", "Q_dps": "deg/s", "theta_deg": "deg", "elevator_deg": "deg",
         "thrust_lbf": "lbf"}

#: the open-loop envelope, a grid: true airspeeds (ft/s) x altitudes (ft); ``--airspeeds`` / ``--altitudes``
#: override it on the command line
ENVELOPE: dict[str, tuple[float, ...]] = {"airspeed_fps": (130.0, 150.0, 170.0, 190.0, 200.0),
                                          "altitude_ft": (1000.0, 3000.0, 5000.0, 8000.0)}
#: open-loop tolerances (issue 22's targets): |analytic - JSBSim| <= abs + rel * |JSBSim|, and what each row verifies
OPEN_LOOP_TOLERANCE: dict[str, dict] = {
    "thrust_lbf": {"abs": 0.0, "rel": 0.02, "verifies": "drag polar and thrust balance in level flight"},
    "alpha_deg": {"abs": 0.1, "rel": 0.0, "verifies": "lift curve: trim angle of attack"},
    "elevator_deg": {"abs": 0.1, "rel": 0.0, "verifies": "pitching-moment balance: trim elevator"},
    "sp_wn_rad_s": {"abs": 0.0, "rel": 0.05, "verifies": "short-period frequency: Cm_alpha, Cm_q, Iyy"},
    "sp_zeta": {"abs": 0.0, "rel": 0.05, "verifies": "short-period damping: Cm_q, Cm_alphadot, CL_alpha"},
    "ph_wn_rad_s": {"abs": 0.0, "rel": 0.05, "verifies": "phugoid frequency: speed stability"},
    "ph_zeta": {"abs": 0.02, "rel": 0.0, "verifies": "phugoid damping: drag and thrust change with speed"},
}


@dataclass(frozen=True)
class ChannelDiff:
    """The analytic-JSBSim difference of one controller's run on one channel: RMS, largest, when, and the
    tolerance (max, rms) it is judged against.
    """

    controller: str
    channel: str
    rms: float
    max_abs: float
    t_max_s: float
    delta_at_max: float
    tolerance: tuple[float, float] | None  # (max, rms), None: reported, not judged

    @property
    def verdict(self) -> str:
        """``pass`` within both tolerances, ``fail`` beyond one (or a non-finite difference), ``-`` not judged."""
        if self.tolerance is None:
            return "-"
        ok = math.isfinite(self.max_abs) and self.max_abs <= self.tolerance[0] and self.rms <= self.tolerance[1]
        return "pass" if ok else "fail"


# -- closed loop -------------------------------------------------------------------------
def fly_both(sc: Scenario, progress=None) -> tuple[ScenarioOutcome, ScenarioOutcome]:
    """The scenario flown on the analytic plant (with the JSBSim aircraft's identified model, without the
    paper's cost reference) and on JSBSim: (analytic outcome, JSBSim outcome).
    """
    # the analytic plant flies the JSBSim aircraft's model; the paper's absolute cost reference is not for it
    as_model = sc.model_copy(update={"aircraft": sc.jsbsim_aircraft, "cost_reference": CostReference()})
    analytic = run_scenario(as_model, "analytic", progress)
    jsbsim = run_scenario(sc, "jsbsim", progress)
    return analytic, jsbsim


def _series(r: RunResult, ch: str) -> np.ndarray | None:
    s = r.channels.get(ch, r.telemetry.get(ch))
    return None if s is None else np.asarray(s, dtype=float)


def channel_diffs(a: RunResult, j: RunResult, tolerance: dict[str, tuple[float, float]]) -> list[ChannelDiff]:
    """RMS and largest difference JSBSim minus analytic per channel over the time both runs cover."""
    n = min(len(a.t), len(j.t))
    internals = [c for c in a.telemetry if c in j.telemetry]
    out = []
    for ch in (*STATE_CHANNELS, *CONTROL_CHANNELS, *internals):
        sa, sj = _series(a, ch), _series(j, ch)
        if sa is None or sj is None or n == 0:
            continue
        d = sj[:n] - sa[:n]
        ok = np.isfinite(d)
        if not ok.any():
            out.append(ChannelDiff(a.controller, ch, math.nan, math.nan, math.nan, math.nan, tolerance.get(ch)))
            continue
        i = int(np.argmax(np.where(ok, np.abs(d), -1.0)))
        out.append(ChannelDiff(a.controller, ch, float(np.sqrt(np.mean(d[ok] ** 2))), float(abs(d[i])),
                               float(a.t[i]), float(d[i]), tolerance.get(ch)))
    return out


def _run_verdict(r: RunResult) -> str:
    """A run's own verdict with the criteria it failed, e.g. "fail (theta_oscillation)", or why it is
    undetermined, "undetermined (final_window: no final window ...)"; "-" if unjudged."""
    failed = sorted(k for k, c in (getattr(r, "criteria", None) or {}).items()
                    if isinstance(c, dict) and c.get("passed") is False)
    verdict = getattr(r, "verdict", "") or "-"
    if failed:
        return f"{verdict} ({', '.join(failed)})"
    reason = getattr(r, "verdict_reason", "") or ""
    return f"{verdict} ({reason})" if verdict == UNDETERMINED and reason else verdict


def _verdict_class(text: str) -> str:
    """The CSS class of a run-verdict cell ("pass", "fail", "undetermined"; "" for an unjudged run)."""
    word = text.split(" ", 1)[0]
    return word if word in VERDICTS else ""


def closed_loop_rows(analytic: ScenarioOutcome, jsbsim: ScenarioOutcome,
                     tolerance: dict[str, tuple[float, float]]) -> list[dict]:
    """One row per controller of the closed-loop comparison: its verdict, both statuses, and per channel
    the RMS and largest difference (:func:`channel_diffs`).
    """
    rows = []
    for a, j in zip(analytic.runs, jsbsim.runs):
        diffs = channel_diffs(a, j, tolerance)
        both_ok = a.status == j.status == "ok"
        verdict = "pass" if both_ok and all(d.verdict != "fail" for d in diffs) else "fail"
        rows.append({
            "controller": a.controller, "verdict": verdict,
            "status_analytic": a.status, "status_jsbsim": j.status,
            "reason": "; ".join(f"{r.plant}: {r.reason}" for r in (a, j) if r.status != "ok"),
            "jperf_analytic": a.info.get("jperf"), "jperf_jsbsim": j.info.get("jperf"),
            # each run's own verdict (criteria judged by harness.run), shown beside its cost
            "run_verdict_analytic": _run_verdict(a), "run_verdict_jsbsim": _run_verdict(j),
            "channels": {d.channel: {"rms": d.rms, "max_abs": d.max_abs, "t_max_s": d.t_max_s,
                                     "jsbsim_minus_analytic": d.delta_at_max,
                                     "tolerance_max": d.tolerance[0] if d.tolerance else None,
                                     "tolerance_rms": d.tolerance[1] if d.tolerance else None,
                                     "verdict": d.verdict} for d in diffs},
        })
    return rows


def channel_unit(ch: str, sc: Scenario | None = None) -> str:
    """The unit of a compared channel: a state's or control's (:data:`UNITS`), else a controller internal's as
    telemetry.png labels it (kq's depends on the scenario's ``ndi.pitch_rate_feedback``)."""
    if ch in UNITS:
        return UNITS[ch]
    return telemetry_quantity(ch, pitch_rate_feedback(sc))[1]


def _overlay_figure(analytic: ScenarioOutcome, jsbsim: ScenarioOutcome, channels: list[str], title: str):
    """Rows of channels; left: analytic solid and JSBSim dashed, one colour per controller; right:
    JSBSim minus analytic. The legend sits outside the axes, right of the figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    width, height = 12.6, 1.9 * len(channels) + 0.6
    fig, axes = plt.subplots(len(channels), 2, figsize=(width, height), sharex=True, squeeze=False)
    # fixed margins in inches (labels left, the legend right, the title on top): tight_layout and a tight crop
    # measured every label twice, half the report's drawing time
    right = 1 - 1.8 / width
    fig.subplots_adjust(left=0.85 / width, right=right, top=1 - 0.45 / height, bottom=0.5 / height, wspace=0.24,
                        hspace=0.22)
    handles = []
    for i, (a, j) in enumerate(zip(analytic.runs, jsbsim.runs)):
        colour = f"C{i % 10}"
        handles.append(plt.Line2D([], [], color=colour, lw=1.4, label=a.controller))
        n = min(len(a.t), len(j.t))
        for row, ch in enumerate(channels):
            sa, sj = _series(a, ch), _series(j, ch)
            if sa is not None:
                axes[row, 0].plot(a.t, sa, color=colour, lw=1.1)
            if sj is not None:
                axes[row, 0].plot(j.t, sj, color=colour, lw=1.1, ls="--")
            if sa is not None and sj is not None and n:
                axes[row, 1].plot(a.t[:n], sj[:n] - sa[:n], color=colour, lw=1.0)
    for row, ch in enumerate(channels):
        unit = f" [{channel_unit(ch, analytic.scenario)}]"
        # a controller internal by its quantity, as telemetry.png labels it
        label = f"{ch}{unit}" if ch in UNITS else telemetry_label(ch, pitch_rate_feedback(analytic.scenario))
        axes[row, 0].set_ylabel(textwrap.fill(label, 22), fontsize=8)
        axes[row, 1].set_ylabel(textwrap.fill(f"JSBSim - analytic{unit}", 22), fontsize=8)
        tol = CHANNEL_TOLERANCE.get(ch)
        if tol:
            for s in (-1, 1):
                axes[row, 1].axhline(s * tol[0], color="k", lw=0.6, ls=":")
        for ax in axes[row]:
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    handles += [plt.Line2D([], [], color="k", lw=1.1, label="analytic plant"),
                plt.Line2D([], [], color="k", lw=1.1, ls="--", label="JSBSim"),
                plt.Line2D([], [], color="k", lw=0.6, ls=":", label="tolerance (max)")]
    fig.suptitle(title, y=1 - 0.12 / height, va="top")
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(right + 0.1 / width, 1 - 0.45 / height), fontsize=8)
    return fig


# -- open loop ---------------------------------------------------------------------------
def tolerance_text(name: str) -> str:
    """``OPEN_LOOP_TOLERANCE[name]`` in words: "2% of JSBSim", "0.1", "0.02 + 5% of JSBSim"."""
    tol = OPEN_LOOP_TOLERANCE[name]
    parts = ([f"{tol['abs']:g}"] if tol["abs"] else []) + ([f"{100 * tol['rel']:g}% of JSBSim"] if tol["rel"] else [])
    return " + ".join(parts) or "0"


def _judge(name: str, analytic: float, jsbsim: float) -> dict:
    """One quantity of one case: the difference analytic - JSBSim, its tolerance
    (:data:`OPEN_LOOP_TOLERANCE`: abs + rel x |JSBSim|), the difference in tolerances (``ratio``:
    1.0 is the limit, the sign the difference's) and the verdict."""
    tol = OPEN_LOOP_TOLERANCE[name]
    limit = tol["abs"] + tol["rel"] * abs(jsbsim)
    diff = analytic - jsbsim
    if not math.isfinite(diff) or not math.isfinite(limit):
        ratio = math.nan
    elif limit > 0:
        ratio = diff / limit
    else:  # a zero tolerance (rel only, JSBSim's value 0): only an exact match is within it
        ratio = 0.0 if diff == 0 else math.copysign(math.inf, diff)
    return {"quantity": name, "verifies": tol["verifies"], "analytic": analytic, "jsbsim": jsbsim,
            "difference": diff, "tolerance": limit, "ratio": ratio,
            "verdict": "pass" if math.isfinite(diff) and abs(diff) <= limit else "fail"}


def _trim_values(m) -> dict[str, float]:
    d = m.trim.as_dict()
    return {"thrust_lbf": d["thrust_lbf"], "alpha_deg": d["alpha_deg"], "elevator_deg": d["elevator_deg"],
            "sp_wn_rad_s": m.short_period.wn_rad_s, "sp_zeta": m.short_period.zeta,
            "ph_wn_rad_s": m.phugoid.wn_rad_s, "ph_zeta": m.phugoid.zeta}


def open_loop_cases(model: str, envelope: dict = ENVELOPE, progress=None) -> list[dict]:
    """One case per grid point (airspeed, altitude) of ``envelope``: trim and modes of the fitted model and
    of JSBSim, each quantity judged by :func:`_judge`. A point where either plant cannot trim is a failing
    case, ``error`` saying which plant and why. ``progress(1)`` is called once per grid point."""
    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.linearise import analytic_modes, jsbsim_modes, jsbsim_phugoid
    from aircraft_models.trim import TrimError

    aircraft = load_aircraft(model)
    fdm_model = getattr(aircraft, "jsbsim_model", None) or model
    cases = []
    for h in envelope["altitude_ft"]:
        for V in envelope["airspeed_fps"]:
            case = {"airspeed_fps": V, "altitude_ft": h, "rows": [], "error": "", "failed": []}
            lin, errors = {}, []
            try:
                lin["analytic"] = analytic_modes(aircraft, V, h)
            except TrimError as exc:
                errors.append(f"the analytic model cannot trim: {exc}")
            try:
                lin["jsbsim"] = jsbsim_modes(fdm_model, V, h)
            except TrimError as exc:
                errors.append(f"JSBSim cannot trim: {exc}")
            if errors:
                case.update(error="; ".join(errors), verdict="fail")
            else:
                vals = {k: _trim_values(m) for k, m in lin.items()}
                # JSBSim's phugoid as the FDM flies it, the engine free (FGLinearization's is kept beside it:
                # at low speed its damping departs from the flown one, aircraft_models.linearise.jsbsim_phugoid)
                flown, rms = jsbsim_phugoid(fdm_model, V, h)
                case["fglinearization_phugoid"] = {"wn_rad_s": vals["jsbsim"]["ph_wn_rad_s"],
                                                   "zeta": vals["jsbsim"]["ph_zeta"], "fit_rms_fps": rms}
                vals["jsbsim"]["ph_wn_rad_s"], vals["jsbsim"]["ph_zeta"] = flown.wn_rad_s, flown.zeta
                case["rows"] = [_judge(q, vals["analytic"][q], vals["jsbsim"][q]) for q in OPEN_LOOP_TOLERANCE]
                case["eigenvalues"] = {k: [[z.real, z.imag] for mode in (m.short_period, m.phugoid)
                                           for z in mode.eigenvalues] for k, m in lin.items()}
                case["failed"] = [r["quantity"] for r in case["rows"] if r["verdict"] != "pass"]
                case["verdict"] = "fail" if case["failed"] else "pass"
            cases.append(case)
            if progress is not None:
                progress(1)
    return cases


def _modes_figure(cases: list[dict], model: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    qs = ("sp_wn_rad_s", "sp_zeta", "ph_wn_rad_s", "ph_zeta")
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.0))
    alts = sorted({c["altitude_ft"] for c in cases})
    for ai, h in enumerate(alts):
        cs = [c for c in cases if c["altitude_ft"] == h and c["rows"]]
        V = [c["airspeed_fps"] for c in cs]
        for ax, q in zip(axes, qs):
            row = [next(r for r in c["rows"] if r["quantity"] == q) for c in cs]
            ax.plot(V, [r["analytic"] for r in row], color=f"C{ai}", marker="o", label=f"analytic, {h:g} ft")
            ax.plot(V, [r["jsbsim"] for r in row], color=f"C{ai}", marker="s", ls="--", label=f"JSBSim, {h:g} ft")
    for ax, q in zip(axes, qs):
        label, short, unit = QUANTITY_LABEL[q]
        ax.set_title(label, fontsize=9)
        ax.set_ylabel(f"{short} [{unit or '-'}]", fontsize=8)
        ax.set_xlabel("true airspeed [ft/s]", fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.suptitle(f"open-loop modes of {model}: fitted analytic model (solid) and JSBSim (dashed)")
    fig.tight_layout()
    fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.0, 0.9), fontsize=8)
    return fig


_CASE_HEADER = ["quantity", "what it verifies", "analytic", "JSBSim", "difference", "tolerance", "in tolerances",
                "verdict"]


def _case_rows(c: dict) -> list[list[object]]:
    return [[r["quantity"], r["verifies"], _fmt(r["analytic"]), _fmt(r["jsbsim"]), _fmt(r["difference"]),
             _fmt(r["tolerance"]), _fmt(r.get("ratio"), ".2f"), r["verdict"]] for r in c["rows"]]


def _case_title(c: dict) -> str:
    return f"Case {c['airspeed_fps']:g} ft/s, {c['altitude_ft']:g} ft: {c['verdict']}"


def _open_loop_intro(cases: list[dict]) -> tuple[str, list[list[object]]]:
    """The section's opening paragraph and the table of tolerances (quantity, tolerance, what it verifies)."""
    V, h = grid_of(cases)
    passed = sum(c["verdict"] == "pass" for c in cases)
    text = (f"Each grid point ({len(V)} airspeeds {', '.join(f'{v:g}' for v in V)} ft/s x {len(h)} altitudes "
            f"{', '.join(f'{a:g}' for a in h)} ft) trims both plants in level flight and linearises them with the "
            "controls and the engine held (analytic: finite-difference Jacobian of Eqs. 1-2; JSBSim: its "
            "FGLinearization, longitudinal block). JSBSim's phugoid is the one the FDM flies, the engine free (a "
            "damped oscillation fitted to its airspeed after an elevator pulse; FGLinearization's, whose damping "
            "departs from it at low speed, is kept in fidelity.json). Tolerance: |analytic - JSBSim| <= abs + rel x "
            "|JSBSim|. "
            f"{passed} of {len(cases)} points pass.")
    return text, [[q, tolerance_text(q), t["verifies"]] for q, t in OPEN_LOOP_TOLERANCE.items()]


_MAP_NOTE = ("The envelope map: per quantity, each grid point coloured by its difference analytic - JSBSim in "
             "tolerances (red: the analytic model above JSBSim, blue: below; within [-1, 1] passes), the value, "
             "a mark (\u2713 within, \u2717 over tolerance, framed) and the difference in the quantity's units; "
             "the last panel the verdict at every point.")
_TABLE_NOTE = ("A row per grid point, a column per quantity: the difference analytic - JSBSim in the "
               "quantity's units, in brackets in tolerances (within [-1, 1] passes), \u2713 within or \u2717 over.")


def _open_loop_md(model: str, cases: list[dict]) -> list[str]:
    intro, tol_rows = _open_loop_intro(cases)
    header, rows, _, _ = summary_table(cases, list(OPEN_LOOP_TOLERANCE))
    lines = [f"## Open-loop fidelity: {model} against JSBSim", "", intro, "",
             *md_table(["quantity", "tolerance", "what it verifies"], tol_rows), "",
             _MAP_NOTE, "", "![envelope map](envelope_map.png)", "",
             "### Every grid point", "", _TABLE_NOTE, "", *md_table(header, rows), "",
             "![modes](modes.png)", "", "### Each case", ""]
    for c in cases:
        lines += ["<details>", f"<summary>{_case_title(c)}</summary>", ""]
        lines += [c["error"]] if c["error"] else md_table(_CASE_HEADER, _case_rows(c))
        lines += ["", "</details>", ""]
    return lines


def _open_loop_html(model: str, cases: list[dict], pngs: dict[str, bytes]) -> list[str]:
    intro, tol_rows = _open_loop_intro(cases)
    header, rows, classes, cells = summary_table(cases, list(OPEN_LOOP_TOLERANCE))
    body = [f"<h2>Open-loop fidelity: {esc(model)} against JSBSim</h2>", f"<p>{esc(intro)}</p>",
            table(["quantity", "tolerance", "what it verifies"], tol_rows),
            f"<p>{esc(_MAP_NOTE)}</p>", img(pngs["envelope_map"], "envelope map"),
            "<h3>Every grid point</h3>", f"<p>{esc(_TABLE_NOTE)}</p>",
            # one line per cell of a quantity (the last column, what fails, may wrap)
            "<style>.grid td{white-space:nowrap}.grid td:last-child{white-space:normal}</style>",
            f"<div class='grid'>{table(header, rows, classes, cells)}</div>",
            img(pngs["modes"], "open-loop modes"), "<h3>Each case</h3>"]
    for c in cases:
        body.append(f"<details><summary class='{c['verdict']}'>{esc(_case_title(c))}</summary>")
        if c["error"]:
            body.append(f"<p>{esc(c['error'])}</p>")
        else:
            body.append(table(_CASE_HEADER, _case_rows(c), [r["verdict"] for r in c["rows"]]))
        body.append("</details>")
    return body


# -- report ------------------------------------------------------------------------------
def _closed_loop_md(sc: Scenario, rows: list[dict]) -> list[str]:
    lines = [f"## Closed loop: {sc.name}", "", sc.description, "",
             f"The controllers model the aircraft with `{sc.jsbsim_aircraft}`; the analytic plant flies that model, "
             "JSBSim flies its FDM. Differences are JSBSim minus analytic.", "",
             *md_table(["controller", "verdict", "Jperf analytic", "run verdict", "Jperf JSBSim", "run verdict",
                        "status"],
                       [[r["controller"], r["verdict"], _fmt(r["jperf_analytic"]), r["run_verdict_analytic"],
                         _fmt(r["jperf_jsbsim"]), r["run_verdict_jsbsim"],
                         f"{r['status_analytic']} / {r['status_jsbsim']}"] for r in rows]), ""]
    for r in rows:
        lines += [f"### {r['controller']}: {r['verdict']}", ""]
        lines += md_table(["channel", "unit", "RMS", "max", "at t [s]", "tolerance max / RMS", "verdict"],
                          [[ch, channel_unit(ch, sc), _fmt(d["rms"]), _fmt(d["jsbsim_minus_analytic"]),
                            _fmt(d["t_max_s"], ".2f"),
                            f"{_fmt(d['tolerance_max'])} / {_fmt(d['tolerance_rms'])}" if d["tolerance_max"] is not None
                            else "not judged", d["verdict"]] for ch, d in r["channels"].items()]) + [""]
    lines += ["![states](states.png)", "", "![controls](controls.png)", ""]
    return lines


def _closed_loop_html(sc: Scenario, rows: list[dict], figs: dict[str, bytes]) -> list[str]:
    body = [f"<h2>Closed loop: {esc(sc.name)}</h2><p>{esc(sc.description)}</p>",
            f"<p>The controllers model the aircraft with <code>{esc(sc.jsbsim_aircraft)}</code>; the analytic plant "
            "flies that model, JSBSim flies its FDM. Differences are JSBSim minus analytic.</p>",
            table(["controller", "verdict", "Jperf analytic", "run verdict", "Jperf JSBSim", "run verdict", "status"],
                  [[r["controller"], r["verdict"], _fmt(r["jperf_analytic"]), r["run_verdict_analytic"],
                    _fmt(r["jperf_jsbsim"]), r["run_verdict_jsbsim"],
                    f"{r['status_analytic']} / {r['status_jsbsim']} {r['reason']}".strip()] for r in rows],
                  [r["verdict"] for r in rows],
                  [["", "", "", _verdict_class(r["run_verdict_analytic"]), "", _verdict_class(r["run_verdict_jsbsim"])]
                   for r in rows])]
    for name, png in figs.items():
        body.append(img(png, name))
    for r in rows:
        body.append(f"<h3>{esc(r['controller'])}: {esc(r['verdict'])}</h3>")
        items = list(r["channels"].items())
        body.append(table(["channel", "unit", "RMS", "max", "at t [s]", "tolerance max / RMS", "verdict"],
                          [[ch, channel_unit(ch, sc), _fmt(d["rms"]), _fmt(d["jsbsim_minus_analytic"]),
                            _fmt(d["t_max_s"], ".2f"),
                            f"{_fmt(d['tolerance_max'])} / {_fmt(d['tolerance_rms'])}"
                            if d["tolerance_max"] is not None else "not judged", d["verdict"]] for ch, d in items],
                          [d["verdict"] if d["verdict"] != "-" else "" for _, d in items]))
    return body


#: the report's figures laid out with fixed margins (nothing drawn outside them): saved uncropped
FIXED_MARGINS = frozenset({"states", "controls", "internals", "doublets"})


def write_report(out_dir: "Path | StagedOutput", title: str, verdict: str, sc: Scenario | None = None,
                 outcomes: tuple[ScenarioOutcome, ScenarioOutcome] | None = None, rows: list[dict] | None = None,
                 model: str | None = None, cases: list[dict] | None = None, doublets: list[dict] | None = None,
                 progress: bool = False) -> None:
    """report.html (self-contained), report.md with the PNGs beside it, and fidelity.json; ``progress``: a bar
    of the figures on stderr (they took 10-100 s, by the machine's load)."""
    from harness.progress import progress_bar

    figures: dict[str, Callable[[], object]] = {}  # drawn below, one by one, under the bar
    if outcomes is not None:
        a, j = outcomes
        figures["states"] = lambda: _overlay_figure(a, j, list(STATE_CHANNELS), f"{sc.name}: states")
        figures["controls"] = lambda: _overlay_figure(a, j, list(CONTROL_CHANNELS), f"{sc.name}: controls")
        # a signal zero throughout on both plants (no gain change rejected) would be an empty panel
        empty = set(empty_signals(a)) & set(empty_signals(j))
        internals = in_panel_order({c for r in a.runs for c in r.telemetry} - empty)
        if internals:
            figures["internals"] = lambda: _overlay_figure(a, j, internals, f"{sc.name}: controller internals")
    if cases is not None:
        figures["envelope_map"] = lambda: envelope_map_figure(
            cases, list(OPEN_LOOP_TOLERANCE), model, {q: tolerance_text(q) for q in OPEN_LOOP_TOLERANCE})
        figures["modes"] = lambda: _modes_figure(cases, model)
    if doublets:
        figures["doublets"] = lambda: doublets_figure(doublets, model)
    pngs: dict[str, bytes] = {}
    with progress_bar(len(figures), "fidelity report: figures", unit="figure", average=True,
                      enabled=progress) as shown:
        for name, draw in figures.items():
            shown.set_postfix_str(name, refresh=False)
            pngs[name] = figure_png(draw(), tight=name not in FIXED_MARGINS)
            shown.update(1)
    md = [f"# {title}", "", f"Overall verdict: **{verdict}**", ""]
    body = [f"<h1>{esc(title)}</h1>", f"<p class='{verdict}'>Overall verdict: <b>{esc(verdict)}</b></p>"]
    if rows is not None:
        md += _closed_loop_md(sc, rows)
        if "internals" in pngs:
            md += ["![controller internals](internals.png)", ""]
        body += _closed_loop_html(sc, rows, {k: v for k, v in pngs.items()
                                             if k not in ("modes", "envelope_map", "doublets")})
    if cases is not None:
        md += _open_loop_md(model, cases)
        body += _open_loop_html(model, cases, pngs)
    if doublets:
        md += _doublets_md(model, doublets)
        body += _doublets_html(model, doublets, pngs["doublets"])
    v = versions()
    md += ["## Versions", "", ", ".join(f"{k} {val}" for k, val in v.items()), ""]
    body.append(f"<h2>Versions</h2><p>{esc(', '.join(f'{k} {val}' for k, val in v.items()))}</p>")
    with atomic_dir(out_dir) as tmp:
        for name, png in pngs.items():
            (tmp / f"{name}.png").write_bytes(png)
        (tmp / "report.md").write_text("\n".join(md))
        (tmp / "report.html").write_text(page(title, body))
        (tmp / "fidelity.json").write_text(strict_json(
            {"scenario": sc.name if sc else None, "model": model, "verdict": verdict, "rows": rows,
             "open_loop": cases, "open_loop_envelope": dict(zip(("airspeed_fps", "altitude_ft"), grid_of(cases)))
             if cases else None, "open_loop_tolerance": OPEN_LOOP_TOLERANCE if cases is not None else None,
             "doublets": [{k: val for k, val in d.items() if k != "series"} for d in doublets] if doublets else None,
             "versions": v}))


_DOUBLET_NOTE = ("From each plant's level trim, the other control held (the throttle, not the thrust), a 1 deg "
                 "elevator doublet (1 s each way) and a 0.05 throttle doublet (3 s each way) flown 30 s; per channel "
                 "the largest |JSBSim - analytic| against 15% of JSBSim's largest excursion plus a floor (0.3 ft/s, "
                 "0.05 deg, 0.1 deg/s): a 5% error in a mode's frequency alone moves a lightly damped response by "
                 "about 15% of its amplitude over one period (harness/studies/doublets.py).")


def _doublet_table(doublets: list[dict]) -> tuple[list[str], list[list[object]], list[str]]:
    head = ["doublet", "condition", *[f"{ch} max / tolerance" for ch in DOUBLET_FLOOR], "verdict"]
    rows: list[list[object]] = [[d["doublet"], f"{d['airspeed_fps']:g} ft/s, {d['altitude_ft']:g} ft",
             *[f"{_fmt(r['max_abs'])} / {_fmt(r['tolerance'])}" for r in d["rows"]], d["verdict"]] for d in doublets]
    return head, rows, [d["verdict"] for d in doublets]


def _doublets_md(model: str, doublets: list[dict]) -> list[str]:
    head, rows, _ = _doublet_table(doublets)
    return [f"## Open-loop doublets: {model} against JSBSim", "", _DOUBLET_NOTE, "", *md_table(head, rows), "",
            "![doublets](doublets.png)", ""]


def _doublets_html(model: str, doublets: list[dict], png: bytes) -> list[str]:
    head, rows, classes = _doublet_table(doublets)
    return [f"<h2>Open-loop doublets: {esc(model)} against JSBSim</h2>", f"<p>{esc(_DOUBLET_NOTE)}</p>",
            table(head, rows, classes), img(png, "open-loop doublets")]


def scenario_tolerances(sc: Scenario) -> dict[str, tuple[float, float]]:
    """:data:`CHANNEL_TOLERANCE` updated by the scenario's own ``fidelity_tolerance`` (channel ->
    ``{max, rms}``), read generically: the field is for the scenario schema to carry."""
    from harness.errors import UserError

    tol = dict(CHANNEL_TOLERANCE)
    for ch, t in (getattr(sc, "fidelity_tolerance", None) or {}).items():
        t = t.model_dump(exclude_none=True) if hasattr(t, "model_dump") else (t if isinstance(t, dict) else {})
        mx, rms = t.get("max"), t.get("rms", t.get("max"))
        if not all(isinstance(v, (int, float)) and v >= 0 for v in (mx, rms)):
            raise UserError(f"{sc.name}: fidelity_tolerance.{ch}: expected {{max, rms}}, non-negative numbers")
        tol[ch] = (float(mx), float(rms))
    return tol


def parse_tolerances(items: list[str], base: dict[str, tuple[float, float]] | None = None
                     ) -> dict[str, tuple[float, float]]:
    """``CHANNEL=MAX`` or ``CHANNEL=MAX/RMS`` (RMS defaults to MAX) over ``base`` (default
    :data:`CHANNEL_TOLERANCE`)."""
    from harness.errors import UserError

    tol = dict(CHANNEL_TOLERANCE if base is None else base)
    for item in items:
        name, sep, value = item.partition("=")
        try:
            parts = [float(v) for v in value.split("/")]
            if not sep or not name or len(parts) > 2 or any(not (p >= 0) for p in parts):
                raise ValueError
        except ValueError:
            raise UserError(f"--tolerance {item!r}: expected CHANNEL=MAX or CHANNEL=MAX/RMS, non-negative") from None
        tol[name] = (parts[0], parts[-1])
    return tol


def parse_grid(text: str, option: str) -> tuple[float, ...]:
    """A comma-separated list of grid values (``--airspeeds 120,160,200``): positive finite numbers, returned
    sorted without repeats."""
    from harness.errors import UserError

    try:
        values = [float(v) for v in text.split(",") if v.strip()]
        if not values or any(not (math.isfinite(v) and v > 0) for v in values):
            raise ValueError
    except ValueError:
        raise UserError(f"{option} {text!r}: expected comma-separated positive numbers, e.g. 120,160,200") from None
    return tuple(sorted(set(values)))


def cmd_fidelity(args: argparse.Namespace) -> int:
    """``harness fidelity``: compare the plants closed and open loop and write the report; returns the exit code."""
    from harness.errors import UserError
    from harness.progress import progress_bar

    if not args.scenario and not args.model:
        raise UserError("fidelity: give a SCENARIO file, --model NAME, or both")
    sc = load_scenario(args.scenario) if args.scenario else None
    tol = parse_tolerances(args.tolerance or [], scenario_tolerances(sc) if sc else None)
    if sc is not None:
        unknown = set(tol) - set(CHANNEL_TOLERANCE)
        model = args.model or (None if args.no_open_loop else sc.jsbsim_aircraft)
        out = Path(args.out) if args.out else Path("runs") / f"{sc.name}_fidelity"
    else:
        unknown, model = set(), args.model
        out = Path(args.out) if args.out else Path("runs") / f"{model}_open_loop"
    envelope = dict(ENVELOPE)  # the grid, each axis overridden by its option
    for key, option, text in (("airspeed_fps", "--airspeeds", args.airspeeds), ("altitude_ft", "--altitudes",
                                                                                args.altitudes)):
        if text:
            envelope[key] = parse_grid(text, option)
    if model is not None:
        from aircraft_models.aircraft import load_aircraft

        load_aircraft(model)  # an unknown aircraft is bad input, before anything flies
    if sc is not None:
        from harness.run import check_critics

        check_critics(sc, "jsbsim")  # both plants fly the JSBSim aircraft's model: its critic, before flying
    target = StagedOutput(out)  # checked and locked before anything is flown
    rows = outcomes = cases = doublets = None
    verdicts = []
    if sc is not None:
        with progress_bar(2 * len(sc.controllers) * int(round(sc.duration_s / sc.dt_s)), f"{sc.name} fidelity") as bar:
            outcomes = fly_both(sc, bar.update)
        telemetry = {c for o in outcomes for r in o.runs for c in r.telemetry}
        if unknown - telemetry:
            raise UserError(f"--tolerance: no channel {sorted(unknown - telemetry)[0]!r} in this scenario's runs")
        rows = closed_loop_rows(*outcomes, tol)
        verdicts += [r["verdict"] for r in rows]
        for r in rows:
            bad = [f"{c} max {_fmt(d['max_abs'])} RMS {_fmt(d['rms'])}" for c, d in r["channels"].items()
                   if d["verdict"] == "fail"]
            print(f"{r['controller']:<20} {r['verdict']:<4}  Jperf analytic {_fmt(r['jperf_analytic']):>10} "
                  f"({r['run_verdict_analytic']})  JSBSim {_fmt(r['jperf_jsbsim']):>10} ({r['run_verdict_jsbsim']})"
                  + (f"  over tolerance: {', '.join(bad)}" if bad else ""))
    if model is not None:
        n_points = len(envelope["airspeed_fps"]) * len(envelope["altitude_ft"])
        with progress_bar(n_points, f"open loop {model}") as bar:
            cases = open_loop_cases(model, envelope, bar.update)
        verdicts += [c["verdict"] for c in cases]
        for c in cases:
            bad = c["failed"] or ([c["error"]] if c["error"] else [])
            print(f"open loop {model} {c['airspeed_fps']:g} ft/s {c['altitude_ft']:g} ft: {c['verdict']}"
                  + (f" ({', '.join(bad)})" if bad else ""))
        print(f"open loop {model}: {sum(c['verdict'] == 'pass' for c in cases)} of {len(cases)} grid points pass")
        with progress_bar(len(DOUBLET_POINTS) * len(DOUBLETS), f"open-loop doublets {model}") as bar:
            doublets = doublet_cases(model, DOUBLET_POINTS, bar.update)
        verdicts += [d["verdict"] for d in doublets]
        for d in doublets:
            bad = [f"{r['channel']} {_fmt(r['max_abs'])} > {_fmt(r['tolerance'])}" for r in d["rows"]
                   if r["verdict"] == "fail"]
            print(f"open-loop {d['doublet']} doublet {d['airspeed_fps']:g} ft/s {d['altitude_ft']:g} ft: {d['verdict']}"
                  + (f" ({', '.join(bad)})" if bad else ""))
    verdict = "pass" if all(v == "pass" for v in verdicts) else "fail"
    title = f"Plant fidelity: {sc.name}" if sc else f"Open-loop fidelity: {model}"
    write_report(target, title, verdict, sc, outcomes, rows, model, cases, doublets, progress=True)
    print(f"verdict: {verdict}")
    print(f"report: {out}/report.html, {out}/report.md")
    return 0 if verdict == "pass" else 1


def register_cli(sub) -> None:
    """Add the ``fidelity`` subcommand to the command line's subparsers."""
    p = sub.add_parser("fidelity", help="compare the analytic plant with JSBSim: closed loop on a scenario, "
                                        "open loop (trim and modes) over the envelope; exit 1 if over tolerance")
    p.add_argument("scenario", nargs="?", help="scenario YAML file (closed-loop comparison)")
    p.add_argument("--model", help="aircraft data file whose open-loop trim and modes to compare with JSBSim "
                                   "(default with a scenario: its jsbsim_aircraft)")
    p.add_argument("--out", help="report directory (default runs/<scenario>_fidelity or runs/<model>_open_loop)")
    p.add_argument("--tolerance", action="append", metavar="CHANNEL=MAX[/RMS]",
                   help="closed-loop tolerance of a channel, overriding the default (repeatable)")
    p.add_argument("--airspeeds", metavar="V1,V2,...",
                   help="open-loop grid's true airspeeds, ft/s (default "
                        f"{','.join(f'{v:g}' for v in ENVELOPE['airspeed_fps'])})")
    p.add_argument("--altitudes", metavar="H1,H2,...",
                   help="open-loop grid's altitudes, ft (default "
                        f"{','.join(f'{h:g}' for h in ENVELOPE['altitude_ft'])})")
    p.add_argument("--no-open-loop", action="store_true", help="with a scenario: skip the open-loop section")
    p.set_defaults(func=cmd_fidelity)
