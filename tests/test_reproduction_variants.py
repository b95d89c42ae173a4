"""The reproduction report's two variants (harness/studies/reproduce.py): the project's default and the
paper's literal one (reject rule, k > 0, '+abc_desired', the approximate inverse), flown through scenario
options; and every SNAC-NDI paper case's cost against the paper's printed value, within the report's band
(1 +- GAP), on the analytic plant.

A row measured outside the band is a strict xfail with its measured ratio and the departure that explains it
(docs/reproduction/report.md, "The literal variant, one departure at a time"): it fails if the row moves into
the band, so the report and these marks are updated together.
"""
from functools import cache
from pathlib import Path

import pytest

from harness.api import scenario_with
from harness.run import run_scenario
from harness.scenario import load_scenario
from harness.studies.reproduce import (
    GAP,
    Row,
    html_page,
    literal_controller,
    literal_scenario,
    markdown,
    snac_ndi_paper_controllers,
    variant_of,
)

SCENARIOS = Path(__file__).parents[1] / "scenarios"
PAPER_CASES = ["cm_alpha_error", "elevator_fail", "engine_fail", "pitch_step_bad_gains", "table3_row1",
               "table3_row2", "table3_row3", "table3_row4", "velocity_step"]


def test_the_paper_cases_are_the_scenarios_with_snac_ndi_paper_costs():
    with_costs = sorted(p.stem for p in SCENARIOS.glob("*.yaml") if snac_ndi_paper_controllers(load_scenario(p)))
    assert with_costs == PAPER_CASES


def test_literal_scenario_sets_the_papers_options_and_nothing_else():
    sc = load_scenario(SCENARIOS / "engine_fail.yaml")
    lit = literal_scenario(sc)
    assert lit.snac_ndi.gain_change.rule == "reject"
    assert lit.snac_ndi.gain_change.max_per_step == sc.snac_ndi.gain_change.max_per_step
    assert (lit.snac_ndi.min_gains.ku, lit.snac_ndi.min_gains.kq, lit.snac_ndi.min_gains.ktheta) == (0, 0, 0)
    assert lit.ndi.inverse == "approximate"
    assert lit.controllers == ["ndi+abc_desired", "snac_ndi+abc_desired", "snac_ndi_sensed+abc_desired"]
    assert (lit.gains, lit.commands, lit.failures, lit.criteria, lit.duration_s) == (
        sc.gains, sc.commands, sc.failures, sc.criteria, sc.duration_s)
    # the default is what the shipped file says
    assert (sc.snac_ndi.gain_change.rule, sc.ndi.inverse) == ("clip", "exact")


@pytest.mark.parametrize("entry, literal", [
    ("snac_ndi+abc", "snac_ndi+abc_desired"), ("snac_ndi+abc_achieved", "snac_ndi+abc_desired"),
    ("ndi+abc_desired", "ndi+abc_desired"), ("snac_ndi_sensed", "snac_ndi_sensed"), ("snac", "snac")])
def test_literal_controller_replaces_only_the_corrector(entry, literal):
    assert literal_controller(entry) == literal


def test_variant_of_names_the_options_each_controller_flew():
    sc = load_scenario(SCENARIOS / "engine_fail.yaml")
    assert variant_of(sc, "snac_ndi+abc") == "step 3 commanded; clip 0.5, floor 0.1/0.5/1; exact inverse; +abc"
    lit = literal_scenario(sc)
    assert variant_of(lit, "snac_ndi_sensed+abc_desired") == \
        "step 3 sensed; reject 0.5, k > 0; approximate inverse; +abc_desired"
    assert variant_of(sc, "ndi+abc") == "exact inverse; +abc"
    assert "no NDI" in variant_of(load_scenario(SCENARIOS / "table3_row1.yaml"), "snac")


def test_report_rows_show_both_variants_and_the_band(tmp_path):
    row = Row("c", "snac_ndi+abc", "ok", 1.1e4, 1.0e4, "", "pass", variant="step 3 commanded; clip 0.5",
              literal_controller="snac_ndi+abc_desired", literal_variant="step 3 commanded; reject 0.5, k > 0",
              literal_status="ok", literal_jperf=2.0e4, literal_verdict="fail",
              literal_why="overshoot_theta_pct 36 > 30")
    assert row.literal_ratio == pytest.approx(2.0)
    md = markdown([row], [], "analytic")
    line = next(x for x in md.splitlines() if x.startswith("| c | snac_ndi+abc |"))
    assert ("| step 3 commanded; clip 0.5 | 1.1e+04 | 1e+04 | 1.100 | snac_ndi+abc_desired | "
            "step 3 commanded; reject 0.5, k > 0 | fail: overshoot_theta_pct 36 > 30 | 2e+04 | 2.000 |") in line
    assert f"{1 - GAP:.2f}-{1 + GAP:.2f}" in md
    page = html_page([row], [], tmp_path, "analytic")
    assert '<td class="fail">fail: overshoot_theta_pct 36 &gt; 30</td><td>2e+04</td><td>2.000</td>' in page


# ------------------------------------------------------------ each SNAC-NDI paper case against the paper

def _out(ratio, why):
    return pytest.mark.xfail(strict=True, reason=f"measured {ratio} of the paper: {why}")


MISPRINT = "Table 3 row 4's printed costs are below row 1's, almost surely misprinted (docs/interpretation.md, 7)"
FIG7 = "our NDI's Fig. 7 oscillation is smaller than the paper's (report note)"
# (case, controller as listed, variant) -> xfail mark where measured outside the band
OUTSIDE = {
    ("cm_alpha_error", "snac_ndi+abc_desired", "default"): _out(0.85, "the paper's corrector, cheaper on the pitch "
                                                                      "failures (interpretation.md, 11)"),
    ("cm_alpha_error", "snac_ndi_sensed+abc", "default"): _out(0.894, "the sensed reading, just outside"),
    ("elevator_fail", "snac_ndi+abc", "default"): _out(0.894, "just outside; clip 2 would be nearer (section 9)"),
    ("elevator_fail", "snac_ndi+abc_desired", "default"): _out(0.78, "the paper's corrector, cheaper"),
    ("elevator_fail", "snac_ndi_sensed+abc", "default"): _out(0.78, "the sensed reading"),
    ("engine_fail", "snac_ndi+abc_desired", "default"): _out(1.13, "the paper's corrector on the engine failure"),
    ("pitch_step_bad_gains", "snac_ndi", "default"): _out(0.73, FIG7),
    ("pitch_step_bad_gains", "snac_ndi_sensed", "default"): _out(0.72, FIG7),
    ("table3_row2", "snac_ndi", "default"): _out(1.29, "pitch gains held at their floor; the approximate inverse "
                                                        "alone gives 1.09"),
    ("table3_row4", "snac_ndi", "default"): _out(6.0, MISPRINT),
    ("table3_row4", "snac_ndi_sensed", "default"): _out(5.5, MISPRINT),
    ("cm_alpha_error", "snac_ndi+abc", "literal"): _out(1.49, "the reject rule alone gives 1.66"),
    ("cm_alpha_error", "snac_ndi_sensed+abc", "literal"): _out(14.7, "the sensed reading with '+abc_desired' "
                                                                     "limit-cycles"),
    ("elevator_fail", "snac_ndi+abc", "literal"): _out(1.54, "the reject rule alone gives 1.74"),
    ("elevator_fail", "snac_ndi_sensed+abc", "literal"): _out(1.72, "the sensed reading with '+abc_desired' "
                                                                    "limit-cycles"),
    ("engine_fail", "snac_ndi+abc", "literal"): _out(1.13, "as with '+abc_desired' alone"),
    ("engine_fail", "snac_ndi_sensed+abc", "literal"): _out(2.2, "limit cycle (theta 5.4 deg p2p)"),
    ("pitch_step_bad_gains", "snac_ndi", "literal"): _out(1.50, "the reject rule alone gives 1.44"),
    ("pitch_step_bad_gains", "snac_ndi_sensed", "literal"): _out(1.66, "the reject rule alone gives 1.65"),
    ("table3_row1", "snac_ndi", "literal"): _out(6.3, "with k > 0 the pitch gains sink towards 0"),
    ("table3_row2", "snac_ndi", "literal"): _out(1.41, "the reject rule alone gives 1.38"),
    ("table3_row3", "snac_ndi", "literal"): _out(0.62, "the approximate inverse alone gives 0.68"),
    ("table3_row3", "snac_ndi_sensed", "literal"): _out(0.88, "the approximate inverse alone gives 0.91"),
    ("table3_row4", "snac_ndi", "literal"): _out(6.3, MISPRINT),
    ("table3_row4", "snac_ndi_sensed", "literal"): _out(5.3, MISPRINT),
}


def _cases():
    out = []
    for case in PAPER_CASES:
        sc = load_scenario(SCENARIOS / f"{case}.yaml")
        controllers = snac_ndi_paper_controllers(sc)
        first: dict[str, str] = {}  # the literal run of a '+abc' row and of its '+abc_desired' row is the same
        for c in controllers:
            first.setdefault(literal_controller(c), c)
        for variant, listed in (("default", controllers), ("literal", list(first.values()))):
            for c in listed:
                marks = [OUTSIDE[(case, c, variant)]] if (case, c, variant) in OUTSIDE else []
                out.append(pytest.param(case, c, variant, marks=marks, id=f"{case}-{c}-{variant}"))
    return out


@cache
def _fly(case: str, variant: str) -> dict:
    """The SNAC-NDI paper controllers of ``case`` flown once per variant: controller -> (status, Jperf)."""
    sc = load_scenario(SCENARIOS / f"{case}.yaml")
    sc = scenario_with(sc, controllers=snac_ndi_paper_controllers(sc))
    if variant == "literal":
        sc = literal_scenario(sc)
    return {r.controller: (r.status, r.info.get("jperf")) for r in run_scenario(sc).runs}


def test_outside_marks_name_existing_rows():
    listed = {tuple(p.values) for p in _cases()}
    assert set(OUTSIDE) <= listed


@pytest.mark.slow
@pytest.mark.parametrize("case, controller, variant", _cases())
def test_snac_ndi_paper_case_within_the_reports_band(case, controller, variant):
    """Jperf within 1 +- GAP of the paper's printed cost (the scenario's paper_jperf)."""
    paper = load_scenario(SCENARIOS / f"{case}.yaml").paper_jperf[controller]
    flown = literal_controller(controller) if variant == "literal" else controller
    status, jperf = _fly(case, variant)[flown]
    assert status == "ok"
    assert abs(jperf / paper - 1) <= GAP, f"{jperf:.4g} vs paper {paper:.4g}: ratio {jperf / paper:.3f}"
