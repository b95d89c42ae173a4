"""The verdict logic of harness/judge/verdicts.py, the scenario's criteria: field, and the verdicts the paper's
cases must get (Fig. 7's limit cycle fails, the Table 3 regulators pass)."""
import math
from pathlib import Path

import pytest
import yaml

from harness.judge.verdicts import (
    DEFAULT_CRITERIA,
    Criterion,
    default_criteria,
    describe_failure,
    failing,
    judge,
    loosened,
    scenario_criteria,
)
from harness.scenario import ScenarioError, load_scenario, parse_scenario

SCENARIOS = Path(__file__).parents[1] / "scenarios"
SETTLED = {"limit_cycle_theta_pp_deg": 0.0, "limit_cycle_elevator_cmd_pp_deg": 0.0,
           "steady_state_error_theta_deg": 0.01,
           "settling_time_theta_s": 8.0, "overshoot_theta_pct": 5.0, "max_load_factor_g": 1.1}


def test_criterion_margins():
    c = Criterion("m", max=0.1)
    assert c.evaluate(0.04) == {"value": 0.04, "limit": {"max": 0.1}, "passed": True, "margin": pytest.approx(0.06)}
    assert c.evaluate(0.17)["passed"] is False and c.evaluate(0.17)["margin"] == pytest.approx(-0.07)
    both = Criterion("m", min=-1.0, max=2.0)
    assert both.evaluate(1.5)["margin"] == pytest.approx(0.5) and both.evaluate(-1.5)["passed"] is False
    assert Criterion("m", min=1.0).evaluate(1.0)["passed"] is True  # a limit is inclusive
    nan = c.evaluate(math.nan)  # a response that never settled fails a limit on its settling time
    assert nan["passed"] is False and nan["value"] is None and nan["margin"] is None


def test_settled_run_passes_and_limit_cycle_fails():
    cs = scenario_criteria()
    criteria, verdict = judge("ok", SETTLED, cs)
    assert verdict == "pass" and failing(criteria) == []
    assert next(iter(criteria)) == "status" and criteria["status"]["passed"] is True
    # defaults whose metric the run lacks (no U step here) are not evaluated
    assert "settling_time_U_s" not in criteria
    cycling = {**SETTLED, "limit_cycle_theta_pp_deg": 0.17, "limit_cycle_elevator_cmd_pp_deg": 3.3}
    criteria, verdict = judge("ok", cycling, cs)
    assert verdict == "fail"
    assert failing(criteria) == ["limit_cycle_theta_pp_deg", "limit_cycle_elevator_cmd_pp_deg"]
    assert describe_failure("limit_cycle_theta_pp_deg", criteria["limit_cycle_theta_pp_deg"]) == \
        "limit_cycle_theta_pp_deg 0.17 > 0.1"


def test_diverged_run_fails_whatever_its_metrics():
    criteria, verdict = judge("diverged", SETTLED, scenario_criteria())
    assert verdict == "fail" and failing(criteria)[0] == "status"
    assert describe_failure("status", criteria["status"]) == "status diverged"


def test_scenario_sets_loosens_and_waives():
    sc = parse_scenario({
        "name": "s", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
        "duration_s": 20, "controllers": ["ndi"],
        "criteria": {"overshoot_theta_pct": {"max": 50, "reason": "the case is about something else"},
                     "limit_cycle_theta_pp_deg": {"max": 0.05},
                     "limit_cycle_elevator_cmd_pp_deg": {},
                     "min_airspeed_fps": {"min": 120}}})
    cs = scenario_criteria(sc.criteria)
    metrics = {**SETTLED, "overshoot_theta_pct": 45.0, "limit_cycle_elevator_cmd_pp_deg": 9.0}
    criteria, verdict = judge("ok", metrics, cs)
    assert verdict == "pass"
    o = criteria["overshoot_theta_pct"]
    assert o["passed"] and o["source"] == "scenario" and o["loosened"] and o["default_limit"] == {"max": 30.0}
    tight = criteria["limit_cycle_theta_pp_deg"]
    assert tight["source"] == "scenario" and tight["loosened"] is False
    assert criteria["limit_cycle_elevator_cmd_pp_deg"]["passed"] is None  # waived: shown, not judged
    assert criteria["min_airspeed_fps"]["passed"] is None  # set by the scenario, not measured here: shown
    notes = loosened(criteria)
    assert [n.split(":")[0] for n in notes] == ["limit_cycle_elevator_cmd_pp_deg", "overshoot_theta_pct"]
    assert notes[0] == "limit_cycle_elevator_cmd_pp_deg: waived (default max 0.5)"
    assert notes[1] == "overshoot_theta_pct: max 50 (default max 30): the case is about something else"


def test_failures_accept_level_2_overshoot():
    """After a failure MIL-F-8785C accepts Level 2: zeta 0.25, 44 % overshoot, instead of Level 1's 30 %."""
    assert default_criteria(False)["overshoot_theta_pct"].max == 30.0
    assert default_criteria(True)["overshoot_theta_pct"].max == 44.0
    z1, z2 = 0.35, 0.25
    assert 100 * math.exp(-math.pi * z1 / math.sqrt(1 - z1 ** 2)) == pytest.approx(30.9, abs=0.1)
    assert 100 * math.exp(-math.pi * z2 / math.sqrt(1 - z2 ** 2)) == pytest.approx(44.4, abs=0.1)


def test_every_default_has_a_reason_and_a_known_metric():
    from harness.judge.metrics import known_metric

    for c in DEFAULT_CRITERIA:
        assert c.reason and known_metric(c.metric) and (c.min is not None or c.max is not None), c


def test_readme_documents_every_default():
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    section = readme[readme.index("## Verdicts"):readme.index("## Layout")]
    for c in DEFAULT_CRITERIA:
        assert f"`{c.metric}`" in section, c.metric
        assert f"{c.max:g}" in section if c.max is not None else f"{c.min:g}" in section


@pytest.mark.parametrize("criteria, expected", [
    ({"settling_time_theta_fps": {"max": 3}}, "criteria: unknown metric 'settling_time_theta_fps'"),
    ({"overshoot_theta_pct": {"min": 5, "max": 1}}, "criteria.overshoot_theta_pct: min 5.0 is above max 1.0"),
    ({"overshoot_theta_pct": {"maximum": 5}}, "criteria.overshoot_theta_pct.maximum: unknown key"),
])
def test_bad_criteria_are_refused(criteria, expected):
    with pytest.raises(ScenarioError, match=expected.replace(".", r"\.").replace("(", r"\(")):
        parse_scenario({"name": "s", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
                        "duration_s": 20, "controllers": ["ndi"], "criteria": criteria}, "f.yaml")


def _fly(name, **changes):
    from harness.run import run_scenario

    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    return {r.controller: r for r in run_scenario(sc.model_copy(update=changes) if changes else sc).runs}


@pytest.mark.slow
def test_fig7_ndi_fails_on_its_limit_cycle_snac_ndi_settles():
    """NDI fails on its limit cycle; SNAC-NDI settles and meets every time-domain criterion. Both fail the
    stability margins (harness.analysis): linearised at the trim with the marginal gains they start from,
    frozen, the loop is unstable (elevator gain margin about -1.2 dB), and only SNAC-NDI's adaptation moves
    its gains away."""
    runs = _fly("pitch_step_bad_gains", controllers=["ndi", "snac_ndi"])
    ndi, sndi = runs["ndi"], runs["snac_ndi"]
    assert ndi.status == "ok" and ndi.verdict == "fail"
    assert failing(ndi.criteria)[0] == "limit_cycle_theta_pp_deg"
    assert 0.12 < ndi.metrics["limit_cycle_theta_pp_deg"] < 0.25
    assert sndi.status == "ok"
    assert [k for k in failing(sndi.criteria) if not k.startswith("margin_")] == [], failing(sndi.criteria)
    assert "margin_elevator_gain_db" in failing(sndi.criteria) and sndi.metrics["margin_elevator_gain_db"] < 0
    for name in ("limit_cycle_theta_pp_deg", "limit_cycle_elevator_cmd_pp_deg"):
        assert sndi.criteria[name]["passed"] and sndi.criteria[name]["source"] == "default"


@pytest.mark.slow
def test_the_papers_corrector_fails_on_its_doublet_limit_cycle_the_default_passes():
    """Eq. (39) as written learns the actuators' lag as model error and keeps the pitch loop hunting
    after a +-3 deg doublet (theta about 1.7 deg peak to peak): an oscillation criterion fails it; the
    default corrector, formed from the achieved surface, settles and passes."""
    runs = _fly("pitch_doublet", controllers=["ndi+abc_desired", "ndi+abc"])
    bad = runs["ndi+abc_desired"]
    assert bad.status == "ok" and bad.verdict == "fail"
    assert failing(bad.criteria)[0].startswith("limit_cycle_")
    assert bad.metrics["limit_cycle_theta_pp_deg"] > 1.0
    assert runs["ndi+abc"].verdict == "pass", failing(runs["ndi+abc"].criteria)


@pytest.mark.slow
@pytest.mark.parametrize("row", [1, 2, 3, 4])
def test_table3_regulators_pass(row):
    runs = _fly(f"table3_row{row}", controllers=["snac", "ndi"])
    for name, r in runs.items():
        assert r.verdict == "pass", (name, [describe_failure(k, r.criteria[k]) for k in failing(r.criteria)])
        assert r.metrics["settling_time_U_s"] < 30.0


@pytest.mark.slow
def test_reproduction_report_shows_verdicts_and_loosened_criteria(tmp_path):
    """The report puts each run's verdict and failing criteria beside its cost, and says which criteria the
    scenario loosened."""
    from harness.studies.reproduce import reproduce

    raw = yaml.safe_load((SCENARIOS / "pitch_step_bad_gains.yaml").read_text())
    raw.update(duration_s=25.0, controllers=["ndi"], paper_jperf={"ndi": 4.809e4}, paper_notes={},
               criteria={"overshoot_theta_pct": {"max": 50, "reason": "a loosened criterion the report must show"}})
    sc = parse_scenario(raw, "pitch_step_bad_gains.yaml")
    rows = reproduce([sc], tmp_path / "rep")
    assert [(r.controller, r.verdict) for r in rows] == [("ndi", "fail")]
    assert rows[0].failing[0].startswith("limit_cycle_theta_pp_deg")
    md = (tmp_path / "rep" / "report.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| pitch_step_bad_gains | ndi |"))
    assert "| fail | limit_cycle_theta_pp_deg" in row
    assert "Criterion set by the scenario: overshoot_theta_pct: max 50 (default max 30)" in md
    assert (tmp_path / "rep" / "cases" / "pitch_step_bad_gains" / "response.png").exists()
    assert "data:image/png;base64" in (tmp_path / "rep" / "report.html").read_text()
