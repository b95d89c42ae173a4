"""``harness reproduce``: fly every paper case and set the project's costs beside the paper's,
with each run's verdict and failing criteria (harness/judge/verdicts.py).

Writes ``report.md`` (with PNG plots beside it) and ``report.html`` (one file, plots
embedded) into the output directory, plus each case's results under ``cases/``.
Every case where Jperf here and in the paper differ by more than 10% carries a
note: the scenario's ``paper_notes`` entry, or a flag saying none is recorded.
"""
from __future__ import annotations

import argparse
import base64
import html
import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from harness.judge.verdicts import UNDETERMINED
from harness.plants import entry
from harness.plants import names as plant_names
from harness.provenance import versions
from harness.report.output import StagedOutput, atomic_dir
from harness.report.plots import FIGURES
from harness.report.results import fmt as _fmt
from harness.report.results import write_result_files
from harness.run import ScenarioOutcome, check_critics, run_scenario
from harness.scenario import Scenario, load_scenario

__all__ = ["GAP", "Row", "html_page", "markdown", "reproduce", "rows_of"]

GAP = 0.10


@dataclass
class Row:
    """One line of the reproduction report: a case's controller, status, Jperf beside the paper's, note,
    verdict and failing criteria.
    """

    case: str
    controller: str
    status: str
    jperf: float
    paper: float | None
    note: str
    verdict: str = ""
    failing: tuple[str, ...] = ()  # "criterion value > limit" phrases, in reporting order
    verdict_reason: str = ""  # why the run is undetermined (or its first failing criterion); "" for a pass
    margins: str = ""  # "GM dB / PM deg" of the elevator loop, linearised about the trim (harness.analysis)

    @property
    def why(self) -> str:
        """The report's failing-criteria cell: every failing criterion, or why the run is undetermined."""
        if self.failing:
            return "; ".join(self.failing)
        return self.verdict_reason if self.verdict == UNDETERMINED else ""

    @property
    def ratio(self) -> float | None:
        """Our Jperf over the paper's, or None without a paper value or a finite Jperf."""
        return self.jperf / self.paper if self.paper and math.isfinite(self.jperf) else None


def rows_of(outcome: ScenarioOutcome) -> list[Row]:
    """The report's rows of one outcome, with a note on every run not ``ok`` and every gap over 10%."""
    from harness.judge.verdicts import describe_failure, failing

    sc = outcome.scenario
    out = []
    for r in outcome.runs:
        row = Row(sc.name, r.controller, r.status, r.info.get("jperf", math.nan), *sc.paper(r.controller, r.plant),
                  r.verdict, tuple(describe_failure(k, r.criteria[k]) for k in failing(r.criteria)),
                  getattr(r, "verdict_reason", "") or "", _margins_cell(r.metrics))
        if r.status != "ok":
            row.note = f"{r.status}: {r.reason}. " + row.note
        elif row.ratio is not None and abs(row.ratio - 1) > GAP and not row.note:
            row.note = "differs by more than 10%; no explanation recorded"
        out.append(row)
    return out


def _margins_cell(metrics: dict) -> str:
    gm, pm = metrics.get("margin_elevator_gain_db"), metrics.get("margin_elevator_phase_deg")
    if gm is None and pm is None:
        return ""
    return f"{_fmt(gm, '.1f')} / {_fmt(pm, '.0f')}"


#: Fig. 7 (pitch_step_bad_gains): the elevator loop's margins at the paper's good gains and at the marginal
#: ones, at the trim (the gains the controllers start from) and at the end of the run (SNAC-NDI's adapted ones)
FIG7_CASE = "pitch_step_bad_gains"


class Fig7Row(NamedTuple):
    """One line of "Fig. 7: the margins": a controller, its gains, where the loop was linearised and the
    elevator loop's margins (None where it could not be linearised, ``error`` says why)."""

    controller: str
    gains: str    # "marginal (0.13/5/8)", "good (0.2/1/2)", "marginal, at 45 s"
    at: str       # "trim" or "45 s"
    gain_margin_db: float | None
    phase_margin_deg: float | None
    error: str = ""

    @property
    def marginal(self) -> bool:
        return self.gains.startswith("marginal")

    def cells(self) -> list[str]:
        """The row as the report's table shows it."""
        if self.error:
            return [self.controller, self.gains, self.at, f"not linearisable: {self.error}", ""]
        return [self.controller, self.gains, self.at, _fmt(self.gain_margin_db, ".2f"),
                _fmt(self.phase_margin_deg, ".1f")]


def fig7_margins(outcomes: list[ScenarioOutcome], plant: str) -> list[Fig7Row]:
    """The elevator loop's margins for Fig. 7's case: the marginal gains it flies and the paper's good ones
    (ku 0.2, kq 1, ktheta 2), about the trim and, for SNAC-NDI's runs flown, at their end."""
    from controllers import registry
    from harness.analysis.linear import linearise_loop
    from harness.analysis.margins import loop_margins

    case = next((o for o in outcomes if o.scenario.name == FIG7_CASE), None)
    if case is None:
        return []
    sc = case.scenario
    good = sc.model_copy(update={"gains": sc.gains.model_copy(update={"ku": 0.2, "kq": 1.0, "ktheta": 2.0})})
    g = sc.gains
    rows = []
    for r in case.runs:
        for label, s, at, run in ((f"marginal ({g.ku:g}/{g.kq:g}/{g.ktheta:g})", sc, None, None),
                                  ("good (0.2/1/2)", good, None, None),
                                  (f"marginal, at {r.t_end:g} s", sc, r.t_end, r)):
            if at is not None and (r.status != "ok" or not registry.uses_critic(r.controller)):
                continue  # NDI's gains do not change: its end is its start
            where = "trim" if at is None else f"{at:g} s"
            try:
                m = loop_margins(linearise_loop(s, r.controller, plant, at_s=at, result=run).loop("elevator"))
            except Exception as exc:  # noqa: BLE001 (a report line, not a crash)
                rows.append(Fig7Row(r.controller, label, where, None, None, str(exc)))
                continue
            rows.append(Fig7Row(r.controller, label, where, m.gain_margin_db, m.phase_margin_deg))
    return rows


FIG7_TEXT = (
    "Fig. 7 asks a margin question: NDI with the marginal gains limit-cycles, SNAC-NDI moves its gains and "
    "settles. Below, the elevator loop broken at the plant input, the closed loop linearised with the "
    "adaptation frozen (harness.analysis; MIL-F-9490D asks 6 dB and 45 deg). A negative gain margin is an "
    "unstable frozen loop: the rate limiter then bounds the growth into the limit cycle the paper shows. "
    "SNAC-NDI starts from the same gains, so its margins at the trim are NDI's; the row at the end of its run "
    "is the loop with the gains it chose.")


def fig7_conclusion(rows: list[Fig7Row], outcomes: list[ScenarioOutcome]) -> str:
    """Whether the margins explain Fig. 7's limit cycle, read off :func:`fig7_margins`' rows and NDI's run."""
    ndi = next((r.gain_margin_db for r in rows if r.controller == "ndi" and r.at == "trim" and r.marginal), None)
    case = next((o for o in outcomes if o.scenario.name == FIG7_CASE), None)
    run = next((r for r in case.runs if r.controller == "ndi"), None) if case else None
    if ndi is None or run is None:
        return ""
    cycle = run.metrics.get("limit_cycle_theta_pp_deg", 0.0) > 0.0 or run.metrics.get(
        "limit_cycle_elevator_cmd_pp_deg", 0.0) > 0.0
    if not cycle:
        text = (f"Here NDI holds no limit cycle with the marginal gains, and its frozen loop agrees: a gain margin "
                f"of {ndi:.2f} dB. Fig. 7's limit cycle is a property of the paper's aircraft, not of this one.")
    elif ndi < 0:
        text = (f"They explain it: with the marginal gains NDI's frozen loop has a negative gain margin "
                f"({ndi:.2f} dB), so it is unstable and grows until the elevator's rate limit holds it in a "
                "limit cycle; with the good gains the same loop has a wide margin.")
    else:
        text = (f"They do not explain it by instability: NDI's loop keeps a gain margin of {ndi:.2f} dB with "
                "the marginal gains; the limit cycle needs the rate limiter's nonlinearity.")
    ends = [(r.controller, r.gain_margin_db) for r in rows if r.at != "trim" and r.gain_margin_db is not None]
    for c, g in ends:
        text += (f" {c} ends stable ({g:.2f} dB)" + (", which is why it settles, but below the 6 dB its gain "
                 "margin criterion asks." if g < 6.0 else ", above the 6 dB its gain margin criterion asks."))
    return text


def _loosened(outcome: ScenarioOutcome) -> list[str]:
    from harness.judge.verdicts import loosened

    return loosened(*(r.criteria for r in outcome.runs))


def markdown(rows: list[Row], outcomes: list[ScenarioOutcome], plant: str, fig7: list[Fig7Row] | None = None) -> str:
    """The reproduction report in Markdown; ``fig7`` the margins of :func:`fig7_margins` (computed if None)."""
    lines = [
        "# Reproduction report",
        "",
        f"Every case of the paper flown on the **{plant}** plant by `harness reproduce`; Jperf is Eq. 42 in",
        "physical units. The ratio is ours over the paper's; every case more than 10% apart carries a note."
        if entry(plant).paper else
        "physical units. The paper's costs are for its analytic aircraft, not for JSBSim's c172p, so none are shown.",
        "Interpretation choices behind these numbers: [interpretation.md](../interpretation.md).",
        "",
        "The verdict judges each run against the acceptance criteria of `harness/judge/verdicts.py` (README,",
        "Verdicts); a failing run lists every criterion it failed, an undetermined one (no criterion failed, one",
        "could not be judged) why.",
        "",
        "| case | controller | status | verdict | failing criteria (or why undetermined) | elevator GM dB / PM deg "
        "| Jperf here | Jperf paper | ratio | note |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r.case} | {r.controller} | {r.status} | {r.verdict} | {r.why} | {r.margins} | "
                     f"{_fmt(r.jperf)} | {_fmt(r.paper)} | {_fmt(r.ratio, '.3f')} | {r.note} |")
    fig7 = fig7_margins(outcomes, plant) if fig7 is None else fig7
    if fig7:
        lines += ["", "## Fig. 7: the margins", "", FIG7_TEXT, "",
                  "| controller | gains (ku/kq/ktheta) | linearised at | elevator GM, dB | elevator PM, deg |",
                  "|---|---|---|---|---|"]
        lines += [f"| {' | '.join(row.cells())} |" for row in fig7]
        lines += ["", fig7_conclusion(fig7, outcomes)]
    lines += ["", "## Cases", ""]
    for o in outcomes:
        sc = o.scenario
        lines += [f"### {sc.name}", "", sc.description, ""]
        lines += [f"Criterion set by the scenario: {n}" + "  " for n in _loosened(o)]
        for png in FIGURES:
            lines.append(f"![{sc.name} {png}](cases/{sc.name}/{png}.png)")
        lines.append("")
    v = versions()
    lines += ["## Versions", "", ", ".join(f"{k} {val}" for k, val in v.items()), ""]
    return "\n".join(lines)


def html_page(md_rows: list[Row], outcomes: list[ScenarioOutcome], root: Path, plant: str,
              fig7: list[Fig7Row] | None = None) -> str:
    """The reproduction report as one self-contained HTML page (figures embedded); ``fig7`` as in
    :func:`markdown`."""
    esc = html.escape
    body = [f"<h1>Reproduction report ({esc(plant)} plant)</h1>",
            "<p>Jperf is Eq. 42 in physical units; ratio = ours / paper's. "
            "Cases more than 10% apart carry a note.</p>",
            ("<p>The verdict judges each run against the acceptance criteria of harness/judge/verdicts.py; a failing "
             "run lists every criterion it failed, an undetermined one (no criterion failed, one could not be "
             "judged) why.</p>"),
            ("<table><tr><th>case</th><th>controller</th><th>status</th><th>verdict</th>"
             "<th>failing criteria (or why undetermined)</th><th>elevator GM dB / PM deg</th>"
             "<th>Jperf here</th><th>Jperf paper</th><th>ratio</th><th>note</th></tr>")]
    for r in md_rows:
        flag = ' class="gap"' if r.ratio is not None and abs(r.ratio - 1) > GAP else ""
        body.append(f"<tr{flag}><td>{esc(r.case)}</td><td>{esc(r.controller)}</td><td>{esc(r.status)}</td>"
                    f"<td class=\"{esc(r.verdict)}\">{esc(r.verdict)}</td><td>{esc(r.why)}</td>"
                    f"<td>{esc(r.margins)}</td>"
                    f"<td>{_fmt(r.jperf)}</td><td>{_fmt(r.paper)}</td><td>{_fmt(r.ratio, '.3f')}</td>"
                    f"<td>{esc(r.note)}</td></tr>")
    body.append("</table>")
    fig7 = fig7_margins(outcomes, plant) if fig7 is None else fig7
    if fig7:
        body += ["<h2>Fig. 7: the margins</h2>", f"<p>{esc(FIG7_TEXT)}</p>",
                 "<table><tr><th>controller</th><th>gains (ku/kq/ktheta)</th><th>linearised at</th>"
                 "<th>elevator GM, dB</th><th>elevator PM, deg</th></tr>"]
        body += ["<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row.cells()) + "</tr>" for row in fig7]
        body += ["</table>", f"<p>{esc(fig7_conclusion(fig7, outcomes))}</p>"]
    for o in outcomes:
        body.append(f"<h2>{esc(o.scenario.name)}</h2><p>{esc(o.scenario.description)}</p>")
        body += [f"<p>Criterion set by the scenario: {esc(n)}</p>" for n in _loosened(o)]
        for png in FIGURES:
            p = root / "cases" / o.scenario.name / f"{png}.png"
            if p.exists():
                data = base64.b64encode(p.read_bytes()).decode()
                body.append(f'<img alt="{esc(o.scenario.name)} {png}" src="data:image/png;base64,{data}">')
    style = ("body{font-family:sans-serif;max-width:70em;margin:auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:2px 6px;font-size:90%}tr.gap td{background:#fff3e0}"
             "td.fail{color:#b00000;font-weight:bold}td.undetermined{color:#8a5a00;background:#ffe082;"
             "font-weight:bold}img{max-width:100%}")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>Reproduction report</title>"
            f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n")


def reproduce(scenarios: list[Scenario], out_dir: "Path | StagedOutput", plant: str | None = None, progress=None,
              traces: bool = False) -> list[Row]:
    """Fly ``scenarios`` (on ``plant``, default each one's) and write the reproduction report into
    ``out_dir`` atomically: each case's result files under ``cases/``, ``report.md`` and ``report.html``;
    returns the report's rows.
    """
    with atomic_dir(out_dir) as tmp:
        outcomes, rows = [], []
        for sc in scenarios:
            o = run_scenario(sc, plant, progress=progress)
            write_result_files(o, tmp / "cases" / sc.name, traces=traces)
            outcomes.append(o)
            rows += rows_of(o)
        plant_name = plant or (scenarios[0].plant if scenarios else "analytic")
        fig7 = fig7_margins(outcomes, plant_name)  # linearised once for both pages
        (tmp / "report.md").write_text(markdown(rows, outcomes, plant_name, fig7), encoding="utf-8")
        (tmp / "report.html").write_text(html_page(rows, outcomes, tmp, plant_name, fig7), encoding="utf-8")
    return rows


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``harness reproduce``: fly every paper case and write the reproduction report; returns the exit code."""
    from harness.errors import UserError
    from harness.progress import progress_bar
    from harness.scenario import shipped_scenarios_dir

    root = Path(args.scenarios) if args.scenarios else shipped_scenarios_dir()
    paths = sorted(root.glob("*.yaml"))
    scenarios = [s for s in (load_scenario(p) for p in paths) if s.paper_jperf]
    if not scenarios:
        raise UserError(f"{root}: no scenario with paper_jperf to reproduce")
    out = Path(args.out) if args.out else Path("runs") / ("reproduction" if (args.plant or "analytic") == "analytic"
                                                          else f"reproduction_{args.plant}")
    for sc in scenarios:  # every critic the report needs, before the first case flies
        check_critics(sc, args.plant)
    target = StagedOutput(out)  # checked and locked before anything is flown
    total = sum(len(s.controllers) * int(round(s.duration_s / s.dt_s)) for s in scenarios)
    with progress_bar(total, "reproduce") as bar:
        rows = reproduce(scenarios, target, args.plant, progress=bar.update, traces=args.traces)
    w = max(len(r.case) for r in rows)
    for r in rows:
        why = r.failing[0] if r.failing else (r.verdict_reason if r.verdict == UNDETERMINED else "")
        print(f"{r.case:<{w}}  {r.controller:<20} {r.status:<8} {r.verdict:<12} {_fmt(r.jperf):>10} "
              f"{_fmt(r.paper):>10} {_fmt(r.ratio, '.3f'):>7}  {why}")
    print(f"report: {out}/report.md, {out}/report.html")
    return 0 if all(r.status == "ok" for r in rows) else 1


def register_cli(sub) -> None:
    """Add the ``reproduce`` subcommand to the command line's subparsers."""
    p = sub.add_parser("reproduce", help="fly every paper case and write the reproduction report")
    p.add_argument("--scenarios", help="directory of scenario files (default: the paper cases shipped with the "
                                       "package, the repository's scenarios/)")
    p.add_argument("--out", help="report directory (default runs/reproduction, or runs/reproduction_jsbsim with "
                                 "--plant jsbsim; the tracked docs/reproduction is regenerated only on purpose, "
                                 "with --out docs/reproduction)")
    p.add_argument("--plant", choices=plant_names(), help="override every scenario's plant")
    p.add_argument("--traces", action="store_true", help="also write each case's timeseries.csv")
    p.set_defaults(func=cmd_reproduce)
