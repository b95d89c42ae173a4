"""``undetermined`` carried everywhere a verdict is shown: ``harness run``'s table, exit code 3 and the
warning of a scenario that leaves no final window, summary.json and the API tables, campaign reports
(undetermined counted apart, not a pass; a table without ``verdict_reason`` still reads), regression
JUnit (``<skipped>``), and the reproduction and fidelity reports."""
from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest
import yaml

import harness
from harness.cli.main import EXIT_RUN_FAILED, EXIT_UNDETERMINED, exit_code, main
from harness.scenario import final_window_warning, parse_scenario

#: a short analytic run whose last command is 2 s before the end: no final window, so undetermined
SHORT = {"name": "short", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
         "duration_s": 5.0, "dt_s": 0.01, "controllers": ["ndi"],
         "commands": [{"channel": "theta", "time_s": 3.0, "size": -1.0}]}


def _write(tmp_path: Path, doc: dict, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


# ---------------------------------------------------------------- the scenario's warning

def test_final_window_warning_names_the_last_event_and_the_duration_that_gives_a_window():
    text = final_window_warning(parse_scenario(SHORT))
    assert text is not None and "the theta command at 3 s" in text and "duration_s 18 gives" in text
    assert final_window_warning(parse_scenario({**SHORT, "duration_s": 18.0})) is None
    assert final_window_warning(parse_scenario({**SHORT, "duration_s": 17.9})) is not None
    failure = {**SHORT, "duration_s": 9.0, "failures": [{"kind": "thrust_scale", "factor": 0.5, "after_s": 4.0}]}
    assert "the thrust_scale failure at 4 s" in final_window_warning(parse_scenario(failure))
    gust = {**SHORT, "duration_s": 20.0, "atmosphere": {"gusts": [{"time_s": 5.0, "length_s": 2.0, "w_fps": 3.0}]}}
    text = final_window_warning(parse_scenario(gust))
    assert "end of the gust at 5 s (7 s)" in text and "duration_s 22 gives" in text
    quiet = {**SHORT, "commands": [], "duration_s": 3.0}
    assert "the start of the run" in final_window_warning(parse_scenario(quiet))
    assert "duration_s 15 gives" in final_window_warning(parse_scenario(quiet))


# ---------------------------------------------------------------- harness run

def test_run_without_a_final_window_exits_3_warns_once_and_says_why(tmp_path, capsys):
    path = _write(tmp_path, SHORT)
    out = tmp_path / "res"
    assert main(["run", str(path), "--out", str(out), "--no-plots"]) == EXIT_UNDETERMINED == 3
    cap = capsys.readouterr()
    warnings = [line for line in cap.err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and warnings[0].startswith(f"warning: {path}: no final window")
    assert "the theta command at 3 s" in warnings[0] and "duration_s 18" in warnings[0]
    row = next(line for line in cap.out.splitlines() if line.startswith("ndi "))
    assert " undetermined " in row and "no final window" in row
    s = json.loads((out / "summary.json").read_text())["controllers"]["ndi"]
    assert s["status"] == "ok" and s["verdict"] == "undetermined" and s["failing_criteria"] == []
    assert "final_window: no final window" in s["verdict_reason"] and "18 s" in s["verdict_reason"]
    assert s["criteria"]["final_window"]["undetermined"] is True
    ov = harness.overview(out)
    assert ov.loc[0, "verdict"] == "undetermined" and ov.loc[0, "verdict_reason"] == s["verdict_reason"]
    assert list(ov.columns[:6]) == ["controller", "plant", "status", "verdict", "verdict_reason", "failing_criteria"]
    v = harness.verdicts(out)
    assert (v["verdict_reason"] == s["verdict_reason"]).all()
    assert v.set_index("criterion").loc["final_window", "passed"] is pd.NA


def test_run_with_one_failing_and_one_undetermined_run_exits_1(tmp_path, capsys):
    """ndi+abc fails a criterion the scenario sets on its bias weights (impossible to meet); ndi, which has no
    such metric, is undetermined: a failure wins, exit 1."""
    doc = {**SHORT, "controllers": ["ndi", "ndi+abc"],
           "criteria": {"abc_weights_bounded_bool": {"min": 2.0, "reason": "test: cannot be met"}}}
    out = tmp_path / "res"
    assert main(["run", str(_write(tmp_path, doc)), "--out", str(out), "--no-plots"]) == EXIT_RUN_FAILED
    table = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())["controllers"]
    assert s["ndi"]["verdict"] == "undetermined" and s["ndi+abc"]["verdict"] == "fail"
    assert s["ndi+abc"]["verdict_reason"].startswith("abc_weights_bounded_bool")
    row = next(line for line in table.splitlines() if line.startswith("ndi+abc "))
    assert " fail " in row and "abc_weights_bounded_bool" in row


def test_exit_code_of_the_runs():
    def run(verdict, status="ok"):
        return SimpleNamespace(verdict=verdict, status=status)

    assert exit_code([run("pass"), run("pass")]) == 0
    assert exit_code([run("pass"), run("undetermined")]) == 3
    assert exit_code([run("undetermined"), run("fail")]) == 1
    assert exit_code([run("undetermined"), run("fail", "diverged")]) == 1
    assert exit_code([run("pass"), run("")]) == 1  # unjudged is not a pass


def test_a_summary_written_before_verdict_reason_still_reads(tmp_path):
    doc = {"plant": "analytic", "controllers": {"ndi": {
        "status": "ok", "reason": "", "t_end_s": 5.0, "jperf": 1.0, "paper_jperf": None, "verdict": "pass",
        "failing_criteria": [], "metrics": {}, "criteria": {"status": {"value": "ok", "limit": "ok", "passed": True,
                                                                       "margin": None, "source": "default"}}}}}
    (tmp_path / "summary.json").write_text(json.dumps(doc))
    assert harness.overview(tmp_path).loc[0, "verdict_reason"] == ""
    assert harness.verdicts(tmp_path).loc[0, "verdict_reason"] == ""


# ---------------------------------------------------------------- campaign report

def _campaign_table(with_reason: bool = True) -> pd.DataFrame:
    verdicts = ["pass", "undetermined", "undetermined", "fail", "pass", "pass", "pass", "pass"]
    df = pd.DataFrame({
        "sample": [0, 1, 2, 3, 0, 1, 2, 3], "seed": range(8), "x": [0.1, 0.2, 0.3, 0.4] * 2,
        "controller": ["ndi"] * 4 + ["ndi+abc"] * 4, "plant": "analytic", "status": "ok", "reason": "",
        "verdict": verdicts,
        "verdict_reason": ["" if v == "pass" else ("final_window: no final window" if v == "undetermined"
                                                   else "max_load_factor_g 4 > 3.8") for v in verdicts],
        "jperf": [1.0, 2.0, 3.0, 4.0, 1.0, 1.0, 1.0, 1.0],
        "criteria.max_load_factor_g.passed": pd.array([True, True, True, False] + [True] * 4, dtype="boolean"),
        "criteria.final_window.passed": pd.array([None, None, None, None] * 2, dtype="boolean"),
    })
    return df if with_reason else df.drop(columns="verdict_reason")


def _campaign():
    spec = SimpleNamespace(name="t", description="", sampling="random", seed=1)
    return SimpleNamespace(spec=spec, paths=["x"], n_samples=4, scenario_path="base.yaml", source="c.yaml")


@pytest.mark.parametrize("with_reason", [True, False], ids=["verdict_reason", "written before verdict_reason"])
def test_campaign_report_counts_undetermined_apart_from_passes(with_reason):
    from harness.campaign.report import html_page, markdown, pass_rates, pass_table, wilson, worst

    df = _campaign_table(with_reason)
    r = pass_rates(df).set_index("controller")
    assert r.loc["ndi", "passed"] == 1 and r.loc["ndi", "undetermined"] == 2 and r.loc["ndi", "samples"] == 4
    assert r.loc["ndi", "pass_rate"] == 0.25 and r.loc["ndi", "undetermined_rate"] == 0.5
    lo, hi = wilson(2, 4)
    assert (r.loc["ndi", "undetermined_ci_low"], r.loc["ndi", "undetermined_ci_high"]) == (lo, hi)
    assert r.loc["ndi+abc", "undetermined"] == 0 and r.loc["ndi+abc", "passed"] == 4
    md = markdown(_campaign(), df, "analytic", {})
    plo, phi = wilson(1, 4)
    assert f"| ndi | 1 | 4 | 0.250 | [{plo:.3f}, {phi:.3f}] | 2 | 0.500 [{lo:.3f}, {hi:.3f}] |" in md
    assert "| ndi+abc | 4 | 4 | 1.000 |" in md and "| 0 | 0.000 [0.000, " in md
    page = html_page(_campaign(), df, "analytic", {})
    assert "<th>undetermined</th>" in page and 'class="undetermined">2</td>' in page
    assert any("ndi " in line and "2 (0.500" in line for line in pass_table(df))
    order = list(worst(df)["ndi"]["verdict"])
    assert order == ["fail", "undetermined", "undetermined", "pass"]
    if with_reason:  # the worst samples say why a run is undetermined, in their "why" column
        assert "final_window: no final window" in md and "<th>why</th>" in page
        assert "<td>final_window: no final window</td>" in page
    else:
        assert "verdict_reason" not in md


def test_campaign_rows_carry_the_verdict_reason():
    from harness.campaign.runner import _rows

    c = SimpleNamespace(sample_seed=lambda k: 7, values=lambda k: {}, controllers=["ndi"])
    failed = _rows(c, 0, "analytic", reason="TrimError: no")
    assert failed[0]["verdict"] == "fail" and failed[0]["verdict_reason"] == "status failed"
    run = SimpleNamespace(controller="ndi", plant="analytic", status="ok", reason="", verdict="undetermined",
                          verdict_reason="final_window: no final window", info={}, t_end=5.0, metrics={},
                          criteria={"final_window": {"passed": None, "undetermined": True}})
    row = _rows(c, 0, "analytic", SimpleNamespace(runs=[run]))[0]
    assert row["verdict"] == "undetermined" and row["verdict_reason"] == "final_window: no final window"
    assert row["criteria.final_window.passed"] is None


# ---------------------------------------------------------------- regression

def _case(verdict: str, reason: str = ""):
    from harness.studies.regress import Case

    return Case("e", "analytic", "ndi", "ok", verdict, {"jperf": 1.0}, verdict_reason=reason)


def test_an_undetermined_case_within_tolerance_is_a_junit_skip_and_a_changed_verdict_a_failure():
    from harness.studies.regress import CaseResult, Tolerances, compare_case, html_report, junit_xml

    und = _case("undetermined", "final_window: no final window")
    same = CaseResult(und, compare_case(und, {"status": "ok", "verdict": "undetermined",
                                             "metrics": {"jperf": 1.0}}, Tolerances(), None))
    assert same.passed and same.undetermined
    moved = CaseResult(und, compare_case(und, {"status": "ok", "verdict": "pass", "metrics": {"jperf": 1.0}},
                                         Tolerances(), None))
    assert not moved.passed and not moved.undetermined
    assert [m.what for m in moved.failures] == ["verdict"]
    assert "baseline 'pass', now 'undetermined'" in moved.failures[0].message()
    ok = CaseResult(_case("pass"), [])
    root = ET.fromstring(junit_xml("s", [same, moved, ok], [], False, {}))
    ts = root.find("testsuite")
    assert ts.get("skipped") == "1" and ts.get("failures") == "1" and root.get("skipped") == "1"
    cases = [tc for tc in ts.iter("testcase") if tc.get("name") == "ndi"]
    assert cases[0].find("skipped").get("message") == "undetermined: final_window: no final window"
    assert cases[0].find("failure") is None
    assert cases[1].find("failure") is not None and cases[1].find("skipped") is None
    assert cases[2].find("skipped") is None and cases[2].find("failure") is None
    page = html_report("s", [same, moved, ok], [], {})
    assert "<tr class=\"undetermined\">" in page and "1 of the cases within tolerance are undetermined" in page


def test_regress_of_a_scenario_without_a_final_window_skips_and_counts_it(tmp_path, capsys):
    (tmp_path / "short.yaml").write_text(yaml.safe_dump(SHORT))
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"name": "t", "decimate": 10, "scenarios": [{"scenario": "short.yaml"}]}))
    junit = tmp_path / "junit.xml"
    args = ["regress", str(suite), "--baseline", str(tmp_path / "baseline"), "--out", str(tmp_path / "out"),
            "--junit", str(junit)]
    assert main([*args, "--update-baseline"]) == 0
    base = json.loads((tmp_path / "baseline" / "baseline.json").read_text())["cases"]["short/analytic/ndi"]
    assert base["verdict"] == "undetermined" and "no final window" in base["verdict_reason"]
    capsys.readouterr()
    assert main(args) == 0  # within tolerance: undetermined is not a regression
    cap = capsys.readouterr()
    assert [line for line in cap.err.splitlines() if line.startswith("warning:")] == [
        f"warning: {tmp_path / 'short.yaml'}: {final_window_warning(parse_scenario(SHORT))}"]
    assert "1 of 1 cases within tolerance (1 of them undetermined, skipped in JUnit)" in cap.out
    assert "UNDETERMINED short/analytic/ndi: " in cap.out
    tc = next(tc for tc in ET.parse(junit).getroot().iter("testcase") if tc.get("name") == "ndi")
    assert "no final window" in tc.find("skipped").get("message")
    doc = json.loads((tmp_path / "out" / "regress.json").read_text())["cases"]["short/analytic/ndi"]
    assert doc["undetermined"] is True and doc["verdict"] == "undetermined"


# ---------------------------------------------------------------- reproduction and fidelity reports

def test_reproduction_report_shows_undetermined_with_its_reason():
    from harness.studies.reproduce import Row, html_page, markdown

    rows = [Row("c", "ndi", "ok", 1.0, None, "", "undetermined", (), "final_window: no final window"),
            Row("c", "ndi+abc", "ok", 1.0, None, "", "fail", ("max_load_factor_g 4 > 3.8",), "max_load_factor_g 4")]
    md = markdown(rows, [], "analytic")
    assert "| c | ndi | ok | undetermined | final_window: no final window |" in md
    assert "| c | ndi+abc | ok | fail | max_load_factor_g 4 > 3.8 |" in md
    page = html_page(rows, [], Path("."), "analytic")
    assert '<td class="undetermined">undetermined</td><td>final_window: no final window</td>' in page
    assert "td.undetermined{" in page


def test_fidelity_run_verdict_shows_undetermined_with_its_reason_and_class():
    from harness.report.htmlpage import STYLE, table
    from harness.studies.fidelity import _run_verdict

    r = SimpleNamespace(verdict="undetermined", verdict_reason="final_window: no final window",
                        criteria={"final_window": {"passed": None, "undetermined": True}})
    assert _run_verdict(r) == "undetermined (final_window: no final window)"
    assert _run_verdict(SimpleNamespace(verdict="pass", criteria={})) == "pass"
    assert ".undetermined{" in STYLE
    html = table(["a", "b"], [["x", "undetermined (why)"]], ["pass"], [["", "undetermined"]])
    assert '<tr class="pass"><td>x</td><td class="undetermined">undetermined (why)</td></tr>' in html


def test_fidelity_closed_loop_html_marks_an_undetermined_run_verdict():
    from harness.studies.fidelity import _closed_loop_html

    row = {"controller": "ndi", "verdict": "pass", "jperf_analytic": 1.0, "jperf_jsbsim": math.nan,
           "run_verdict_analytic": "undetermined (final_window: no final window)", "run_verdict_jsbsim": "pass",
           "status_analytic": "ok", "status_jsbsim": "ok", "reason": "", "channels": {}}
    sc = SimpleNamespace(name="s", description="", jsbsim_aircraft="c172p")
    body = "".join(_closed_loop_html(sc, [row], {}))
    assert '<td class="undetermined">undetermined (final_window: no final window)</td>' in body
    assert '<td class="pass">pass</td>' in body
