"""``harness reproduce``: fly every paper case and set the project's costs beside the paper's,
with each run's verdict and failing criteria (harness/judge/verdicts.py).

Writes ``report.md`` (with PNG plots beside it) and ``report.html`` (one file, plots
embedded) into the output directory, plus each case's results under ``cases/``.
Every case where Jperf here and in the paper differ by more than 10% carries a
note: the scenario's ``paper_notes`` entry, or a flag saying none is recorded.

Every case is flown twice: as its scenario file says (the project's default variant) and as the paper's
text prescribes where the default departs from it (:func:`literal_scenario`: the reject rule, the bare
k > 0 test, Eq. 39's corrector as written, the approximate inverse of Eq. 33), through scenario options
only. Each row names the variant of each number (:func:`variant_of`).
"""
from __future__ import annotations

import argparse
import base64
import html
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from harness.judge.verdicts import UNDETERMINED
from harness.plants import entry
from harness.plants import names as plant_names
from harness.provenance import versions
from harness.report.htmlpage import inline_md, md_table
from harness.report.output import StagedOutput, atomic_dir
from harness.report.plots import FIGURES
from harness.report.results import fmt as _fmt
from harness.report.results import write_result_files
from harness.run import ScenarioOutcome, check_critics, run_scenario
from harness.scenario import Scenario, load_scenario

__all__ = ["GAP", "LITERAL_CORRECTOR", "LITERAL_TEXT", "Row", "html_page", "literal_controller", "literal_scenario",
           "footnotes", "markdown", "reproduce", "rows_of", "variant_of",
           "DEPARTURES", "DepartureRow", "departure_rows", "snac_ndi_paper_controllers"]

#: the band of the report: a cost within 1 +- GAP of the paper's reproduces it; every row outside carries a note
GAP = 0.10

#: the paper's corrector, Eq. 39 as written (docs/interpretation.md, 11)
LITERAL_CORRECTOR = "+abc_desired"

LITERAL_TEXT = (
    "Two variants are flown. *Default*: the scenario file as shipped, the project's choices "
    "(docs/interpretation.md): SNAC-NDI's gains clipped to `max_per_step` and floored at `min_gains` (section 9), "
    "the `+abc` corrector (modelling error from the commanded controls through the modelled actuators, section 11) "
    "and the exact inverse (section 10). *Literal*: the paper's text where the default departs from it, through "
    "scenario options only: `snac_ndi.gain_change.rule: reject` (an update moving a gain of a loop by more than "
    "`max_per_step` is refused and the previous gains kept; the paper says only \"bounded and small\", so the "
    "bound stays the scenario's), `min_gains` 0 (the bare Hurwitz test k > 0), every corrector replaced by "
    "`+abc_desired` (Eq. 39 as written) and `ndi.inverse: approximate` (Eq. 33, \"an approximate NDI controller "
    "... was used in this study\"). Both readings of Sec. III.C step 3 fly in both variants: `snac_ndi` (the "
    "model assigned to the commanded point) and `snac_ndi_sensed` (SNAC at the sensed deviation). The *flown* "
    "cells say which options each number comes from; the literal controller is the row's with its corrector "
    "replaced, so a `+abc` row and its `+abc_desired` row share their literal run.")


def literal_controller(entry: str) -> str:
    """The controller ``entry`` flies in the paper's literal variant: its corrector, if any, replaced by the
    paper's (``snac_ndi+abc`` -> ``snac_ndi+abc_desired``); without one, itself."""
    from controllers import registry

    base, adaptive = registry.parse(entry)
    return base + LITERAL_CORRECTOR if adaptive else entry


def _reject(sc: Scenario) -> Scenario:
    from harness.api import scenario_with

    g = sc.snac_ndi.gain_change.model_copy(update={"rule": "reject"})
    return scenario_with(sc, snac_ndi=sc.snac_ndi.model_copy(update={"gain_change": g}))


def _bare_hurwitz(sc: Scenario) -> Scenario:
    from harness.api import scenario_with

    f = sc.snac_ndi.min_gains.model_copy(update={"ku": 0.0, "kq": 0.0, "ktheta": 0.0})
    return scenario_with(sc, snac_ndi=sc.snac_ndi.model_copy(update={"min_gains": f}))


def _paper_corrector(sc: Scenario) -> Scenario:
    from harness.api import scenario_with

    return scenario_with(sc, controllers=list(dict.fromkeys(literal_controller(c) for c in sc.controllers)),
                         paper_jperf={}, paper_notes={})


def _approximate(sc: Scenario) -> Scenario:
    from harness.api import scenario_with

    return scenario_with(sc, ndi=sc.ndi.model_copy(update={"inverse": "approximate"}))


#: the paper's literal variant, one departure from the default at a time: (label, the scenario with it)
DEPARTURES = (("reject", _reject), ("k > 0", _bare_hurwitz), (LITERAL_CORRECTOR, _paper_corrector),
              ("approximate inverse", _approximate))


def literal_scenario(sc: Scenario) -> Scenario:
    """``sc`` as the paper's text prescribes it where the project's default departs from it (every step of
    :data:`DEPARTURES`): the reject rule (at the scenario's ``max_per_step``), ``min_gains`` 0 (k > 0), the
    paper's corrector (:func:`literal_controller`) and the approximate inverse (Eq. 33). Everything else (gains,
    commands, failures, criteria) unchanged."""
    for _, step in DEPARTURES:
        sc = step(sc)
    return sc


def snac_ndi_paper_controllers(sc: Scenario) -> list[str]:
    """The SNAC-NDI controllers (either reading of step 3, any corrector) the paper prints a cost for in ``sc``."""
    return [c for c in sc.controllers if c.startswith("snac_ndi") and c in sc.paper_jperf]


class DepartureRow(NamedTuple):
    """One SNAC-NDI paper case flown with each departure of :data:`DEPARTURES` alone, then all of them:
    ``costs`` maps "default", each departure's label and "literal" to (status, Jperf)."""

    case: str
    controller: str
    paper: float
    costs: dict[str, tuple[str, float]]


def departure_rows(sc: Scenario, plant: str | None, progress=None) -> list[DepartureRow]:
    """The SNAC-NDI paper controllers of ``sc`` flown with the default, each departure alone and all four."""
    from harness.api import scenario_with

    ctrls = snac_ndi_paper_controllers(sc)
    if not ctrls or not entry(plant or sc.plant).paper:
        return []
    base = scenario_with(sc, controllers=ctrls)
    flown = {"default": base, **{label: step(base) for label, step in DEPARTURES}, "literal": literal_scenario(base)}
    runs = {label: {r.controller: r for r in run_scenario(s, plant, progress=progress).runs}
            for label, s in flown.items()}
    out = []
    for c in ctrls:
        costs = {}
        for label, by in runs.items():
            r = by.get(c) or by.get(literal_controller(c))
            costs[label] = (r.status, r.info.get("jperf", math.nan)) if r is not None else ("", math.nan)
        out.append(DepartureRow(sc.name, c, sc.paper_jperf[c], costs))
    return out


DEPARTURES_TEXT = (
    "Each SNAC-NDI case the paper prints a cost for, flown with the default, with one departure of the literal "
    "variant at a time, and with all four (the literal column above); Jperf (ratio to the paper). The departure "
    "whose column moves the cost is the reason the literal variant differs from the default.")


def _cost_cell(status: str, jperf: float, paper: float) -> str:
    if status != "ok":
        return status or "-"
    return f"{_fmt(jperf)} ({_fmt(jperf / paper, '.2f')})"


def variant_of(sc: Scenario, controller: str, plant: str = "analytic") -> str:
    """What ``controller`` flew in ``sc`` on ``plant``, in the words of the report's *flown* cells: the reading
    of step 3, SNAC-NDI's gain rule and floor (the one its run used: the scenario's, else the modelled
    aircraft's own), the inverse and the corrector, each where the controller has it."""
    from aircraft_models.aircraft import load_aircraft
    from controllers import registry
    from harness.assembly import snac_ndi_floor
    from harness.plants import model_aircraft

    base, adaptive = registry.parse(controller)
    if base in ("snac", "lqr"):
        return "no NDI, no corrector (same in both variants)"
    parts = []
    if base.startswith("snac_ndi"):
        reading = {"snac_ndi": "commanded", "snac_ndi_offset": "offset", "snac_ndi_sensed": "sensed"}.get(base, base)
        g, f = sc.snac_ndi.gain_change, snac_ndi_floor(sc, load_aircraft(model_aircraft(sc, plant)))
        floor = "k > 0" if (f.ku, f.kq, f.ktheta) == (0.0, 0.0, 0.0) else f"floor {f.ku:g}/{f.kq:g}/{f.ktheta:g}"
        parts += [f"step 3 {reading}", f"{g.rule} {g.max_per_step:g}, {floor}"]
    parts.append(f"{sc.ndi.inverse} inverse")
    if adaptive:
        parts.append(controller[len(base):])
    return "; ".join(parts)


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
    variant: str = ""  # what this row's Jperf flew (:func:`variant_of`)
    literal_controller: str = ""  # the paper's literal variant of the row (:func:`literal_scenario`)
    literal_variant: str = ""
    literal_status: str = ""
    literal_jperf: float = math.nan
    literal_verdict: str = ""
    literal_why: str = ""  # its first failing criterion, or why it did not end ok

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

    @property
    def literal_ratio(self) -> float | None:
        """The literal variant's Jperf over the paper's, or None."""
        return self.literal_jperf / self.paper if self.paper and math.isfinite(self.literal_jperf) else None

    @property
    def literal_cell(self) -> str:
        """The literal variant's verdict and, failing, its first failing criterion (or why it did not end ok)."""
        if not self.literal_controller:
            return ""
        if self.literal_status != "ok":
            return f"{self.literal_status}: {self.literal_why}"
        return self.literal_verdict + (f": {self.literal_why}" if self.literal_why else "")


def rows_of(outcome: ScenarioOutcome, literal: ScenarioOutcome | None = None) -> list[Row]:
    """The report's rows of one outcome, with a note on every run not ``ok`` and every gap over 10%; with
    ``literal`` (the outcome of :func:`literal_scenario`) each row also carries its literal variant's run."""
    from harness.judge.verdicts import describe_failure, failing

    sc = outcome.scenario
    lit = {r.controller: r for r in literal.runs} if literal is not None else {}
    out = []
    for r in outcome.runs:
        row = Row(sc.name, r.controller, r.status, r.info.get("jperf", math.nan), *sc.paper(r.controller, r.plant),
                  r.verdict, tuple(describe_failure(k, r.criteria[k]) for k in failing(r.criteria)),
                  getattr(r, "verdict_reason", "") or "", _margins_cell(r.metrics),
                  variant_of(sc, r.controller, r.plant))
        lr = lit.get(literal_controller(r.controller)) if literal is not None else None
        if lr is not None:
            fails = failing(lr.criteria)
            why = (lr.reason if lr.status != "ok" else describe_failure(fails[0], lr.criteria[fails[0]]) if fails
                   else (getattr(lr, "verdict_reason", "") or "") if lr.verdict == UNDETERMINED else "")
            row.literal_controller = lr.controller
            row.literal_variant = variant_of(literal.scenario, lr.controller, lr.plant)
            row.literal_status, row.literal_jperf = lr.status, lr.info.get("jperf", math.nan)
            row.literal_verdict, row.literal_why = lr.verdict, why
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


def _departure_table(deps: list[DepartureRow]) -> tuple[list[str], list[list[str]]]:
    head = ["case", "controller", "Jperf paper", "default", *(label for label, _ in DEPARTURES), "literal (all four)"]
    body = [[d.case, d.controller, _fmt(d.paper)] + [_cost_cell(*d.costs[k], d.paper) for k in
                                                      ["default", *(label for label, _ in DEPARTURES), "literal"]]
            for d in deps]
    return head, body


def footnotes(rows: list[Row]) -> tuple[list[int | None], list[str]]:
    """The rows' notes as footnotes: per row the number of its note (None without one), and the notes in
    order; rows with the same note share its number, so the table keeps one line a row."""
    numbers: dict[str, int] = {}
    refs: list[int | None] = []
    for r in rows:
        if r.note:
            refs.append(numbers.setdefault(r.note, len(numbers) + 1))
        else:
            refs.append(None)
    return refs, list(numbers)


def _note_link(ref: int | None) -> str:
    """The HTML table's note cell: a link to footnote ``ref`` ("" without one)."""
    return f'<a href="#note-{ref}">[{ref}]</a>' if ref else ""


def markdown(rows: list[Row], outcomes: list[ScenarioOutcome], plant: str, fig7: list[Fig7Row] | None = None,
             departures: list[DepartureRow] | None = None) -> str:
    """The reproduction report in Markdown; ``fig7`` the margins of :func:`fig7_margins` (computed if None),
    ``departures`` the rows of :func:`departure_rows` (none shown if None)."""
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
        LITERAL_TEXT,
        "",
        f"The band: a ratio within {1 - GAP:.2f}-{1 + GAP:.2f} reproduces the paper's cost; a row outside it carries "
        "a note (on the default variant). `tests/test_reproduction_variants.py` checks every SNAC-NDI row, both "
        "variants, against this band.",
        "",
        "| case | controller | status | verdict | failing criteria (or why undetermined) "
        "| elevator GM dB / PM deg | flown (default) | Jperf here | Jperf paper | ratio | literal: controller "
        "| literal: flown | literal: verdict | literal: Jperf | literal: ratio | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    refs, notes = footnotes(rows)
    for r, ref in zip(rows, refs):
        lit = r.literal_controller != ""
        lines.append(f"| {r.case} | {r.controller} | {r.status} | {r.verdict} | {r.why} | {r.margins} | "
                     f"{r.variant} | {_fmt(r.jperf)} | {_fmt(r.paper)} | {_fmt(r.ratio, '.3f')} | "
                     f"{r.literal_controller} | {r.literal_variant} | {r.literal_cell} | "
                     f"{_fmt(r.literal_jperf) if lit else ''} | {_fmt(r.literal_ratio, '.3f') if lit else ''} | "
                     f"{f'[{ref}](#note-{ref})' if ref else ''} |")
    if notes:
        lines += ["", "Notes:", ""]
        lines += [f"{i}. <a id=\"note-{i}\"></a>{n}" for i, n in enumerate(notes, 1)]
    if departures:
        head, body = _departure_table(departures)
        lines += ["", "## The literal variant, one departure at a time", "", DEPARTURES_TEXT, "",
                  *md_table(head, body)]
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
              fig7: list[Fig7Row] | None = None, departures: list[DepartureRow] | None = None) -> str:
    """The reproduction report as one self-contained HTML page (figures embedded); ``fig7`` and
    ``departures`` as in :func:`markdown`."""
    esc = html.escape
    body = [f"<h1>Reproduction report ({esc(plant)} plant)</h1>",
            "<p>Jperf is Eq. 42 in physical units; ratio = ours / paper's. "
            f"Cases more than {GAP:.0%} apart carry a note.</p>",
            f"<p>{inline_md(LITERAL_TEXT)}</p>",
            ("<p>The verdict judges each run against the acceptance criteria of harness/judge/verdicts.py; a failing "
             "run lists every criterion it failed, an undetermined one (no criterion failed, one could not be "
             "judged) why.</p>"),
            ("<table><tr><th>case</th><th>controller</th><th>status</th><th>verdict</th>"
             "<th>failing criteria (or why undetermined)</th><th>elevator GM dB / PM deg</th>"
             "<th>flown (default)</th><th>Jperf here</th><th>Jperf paper</th><th>ratio</th><th>literal: controller</th>"
             "<th>literal: flown</th><th>literal: verdict</th><th>literal: Jperf</th><th>literal: ratio</th>"
             "<th>note</th></tr>")]
    refs, notes = footnotes(md_rows)
    for r, ref in zip(md_rows, refs):
        flag = ' class="gap"' if r.ratio is not None and abs(r.ratio - 1) > GAP else ""
        lit = r.literal_controller != ""
        body.append(f"<tr{flag}><td>{esc(r.case)}</td><td>{esc(r.controller)}</td><td>{esc(r.status)}</td>"
                    f"<td class=\"{esc(r.verdict)}\">{esc(r.verdict)}</td><td>{esc(r.why)}</td>"
                    f"<td>{esc(r.margins)}</td><td>{esc(r.variant)}</td>"
                    f"<td>{_fmt(r.jperf)}</td><td>{_fmt(r.paper)}</td><td>{_fmt(r.ratio, '.3f')}</td>"
                    f"<td>{esc(r.literal_controller)}</td><td>{esc(r.literal_variant)}</td>"
                    f"<td class=\"{esc(r.literal_verdict)}\">{esc(r.literal_cell)}</td>"
                    f"<td>{_fmt(r.literal_jperf) if lit else ''}</td>"
                    f"<td>{_fmt(r.literal_ratio, '.3f') if lit else ''}</td>"
                    f"<td>{_note_link(ref)}</td></tr>")
    body.append("</table>")
    if notes:  # footnotes, not a column: a column of paragraphs made every row a wall of text
        items = "".join(f"<li id='note-{i}'>{inline_md(n)}</li>" for i, n in enumerate(notes, 1))
        body.append(f"<ol class='notes'>{items}</ol>")
    if departures:
        head, rows_ = _departure_table(departures)
        body += ["<h2>The literal variant, one departure at a time</h2>", f"<p>{inline_md(DEPARTURES_TEXT)}</p>",
                 "<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in head) + "</tr>"]
        body += ["<tr>" + "".join(f"<td>{esc(c)}</td>" for c in b) + "</tr>" for b in rows_]
        body.append("</table>")
    fig7 = fig7_margins(outcomes, plant) if fig7 is None else fig7
    if fig7:
        body += ["<h2>Fig. 7: the margins</h2>", f"<p>{inline_md(FIG7_TEXT)}</p>",
                 "<table><tr><th>controller</th><th>gains (ku/kq/ktheta)</th><th>linearised at</th>"
                 "<th>elevator GM, dB</th><th>elevator PM, deg</th></tr>"]
        body += ["<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row.cells()) + "</tr>" for row in fig7]
        body += ["</table>", f"<p>{inline_md(fig7_conclusion(fig7, outcomes))}</p>"]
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
             "font-weight:bold}img{max-width:100%}ol.notes li{font-size:90%;margin:0.3em 0}")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>Reproduction report</title>"
            f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n")


def reproduce(scenarios: list[Scenario], out_dir: "Path | StagedOutput", plant: str | None = None,
              progress: Callable[[int, str], object] | None = None, traces: bool = False,
              literal: bool = True) -> list[Row]:
    """Fly ``scenarios`` (on ``plant``, default each one's), and with ``literal`` each one's
    :func:`literal_scenario` too, and write the reproduction report into ``out_dir`` atomically: each case's
    result files under ``cases/`` (the literal variant's under ``cases/NAME/literal``), ``report.md`` and
    ``report.html``; returns the report's rows.

    ``progress(done, what)`` says what is being done now (``done`` 0) and counts ``len(scenarios) + 1`` units
    of work finished (``done`` 1): each case (its flights, plots and departures), then the report's own pages.
    """
    def tell(done: int, what: str) -> None:
        if progress is not None:
            progress(done, what)

    def flying(what: str):  # run_scenario's step counts, as "still at it" notices
        return lambda _n: tell(0, what)

    with atomic_dir(out_dir) as tmp:
        outcomes, rows, deps = [], [], []
        for sc in scenarios:
            o = run_scenario(sc, plant, progress=flying(f"{sc.name}: flying"))
            tell(0, f"{sc.name}: plots")
            write_result_files(o, tmp / "cases" / sc.name, traces=traces)
            lo = None
            if literal:
                lo = run_scenario(literal_scenario(sc), plant, progress=flying(f"{sc.name}: the literal variant"))
                write_result_files(lo, tmp / "cases" / sc.name / "literal", plots=False, traces=traces)
                deps += departure_rows(sc, plant, progress=flying(f"{sc.name}: each departure alone"))
            outcomes.append(o)
            rows += rows_of(o, lo)
            tell(1, f"{sc.name}: done")
        plant_name = plant or (scenarios[0].plant if scenarios else "analytic")
        tell(0, "Fig. 7 margins")
        fig7 = fig7_margins(outcomes, plant_name)  # linearised once for both pages
        tell(0, "writing the report")
        (tmp / "report.md").write_text(markdown(rows, outcomes, plant_name, fig7, deps), encoding="utf-8")
        (tmp / "report.html").write_text(html_page(rows, outcomes, tmp, plant_name, fig7, deps), encoding="utf-8")
        tell(1, "report written")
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
    literal = not args.no_literal
    # one unit per case (its plots take longer than its flights), then the report: the time left is honest
    with progress_bar(len(scenarios) + 1, "reproduce", unit="case", average=True) as bar:

        def progress(done: int, what: str) -> None:
            bar.set_postfix_str(what, refresh=False)
            bar.update(done)  # 0: the phase and the elapsed time shown, at the bar's own pace

        rows = reproduce(scenarios, target, args.plant, progress=progress, traces=args.traces, literal=literal)
    w = max(len(r.case) for r in rows)
    print(f"{'case':<{w}}  {'controller':<20} {'status':<8} {'verdict':<12} {'Jperf':>10} {'paper':>10} "
          f"{'ratio':>7} {'literal':>10} {'ratio':>7}  first failing criterion (default)")
    for r in rows:
        why = r.failing[0] if r.failing else (r.verdict_reason if r.verdict == UNDETERMINED else "")
        print(f"{r.case:<{w}}  {r.controller:<20} {r.status:<8} {r.verdict:<12} {_fmt(r.jperf):>10} "
              f"{_fmt(r.paper):>10} {_fmt(r.ratio, '.3f'):>7} "
              f"{_fmt(r.literal_jperf) if r.literal_controller else '':>10} "
              f"{_fmt(r.literal_ratio, '.3f') if r.literal_controller else '':>7}  {why}")
    print(f"report: {out}/report.md, {out}/report.html")
    # the default variant decides the exit code; the literal one is reported, and may diverge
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
    p.add_argument("--no-literal", action="store_true", help="fly only the default variant, not also the paper's "
                   "literal one (reject rule, k > 0, '+abc_desired', approximate inverse)")
    p.set_defaults(func=cmd_reproduce)
