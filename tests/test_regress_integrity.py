"""``harness regress`` baselines that cannot lie: a fresh baseline meets itself exactly (round-trip traces),
a missing or damaged trace fails its cases naming the file, a damaged ``baseline.json`` is one line and
exit 2, and "the scenario definition changed" is said only when it did (issue 19, items 9-13)."""
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from harness.cli.main import main
from harness.scenario import Scenario, parse_scenario
from harness.studies.regress import TRACE_CHANNELS, baseline_trace, definition_sha256, read_baseline

#: no trace tolerances: every channel must meet FALLBACK_TOLERANCE (1e-9 + 1e-6 of its range), which a
#: trace stored with 8 significant digits does not
SCENARIO = {"name": "short_step", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
            "duration_s": 2.0, "dt_s": 0.01, "commands": [{"channel": "U", "time_s": 0.5, "size": 5.0}],
            "controllers": ["ndi", "ndi+abc"]}


def _write_suite(d: Path, scenario: dict = SCENARIO) -> Path:
    (d / "short_step.yaml").write_text(yaml.safe_dump(scenario))
    (d / "suite.yaml").write_text(yaml.safe_dump({"name": "t", "decimate": 10,
                                                  "scenarios": [{"scenario": "short_step.yaml"}]}))
    return d / "suite.yaml"


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> Path:
    """A suite and the baseline ``--update-baseline`` wrote for it (flown once for the module)."""
    d = tmp_path_factory.mktemp("fresh")
    suite = _write_suite(d)
    assert main(["regress", str(suite), "--baseline", str(d / "baseline"), "--update-baseline"]) == 0
    return d


@pytest.fixture
def work(fresh, tmp_path) -> Path:
    """A private copy of the fresh suite and baseline."""
    shutil.copytree(fresh, tmp_path / "w")
    return tmp_path / "w"


def _regress(d: Path) -> int:
    return main(["regress", str(d / "suite.yaml"), "--baseline", str(d / "baseline"), "--out", str(d / "out"),
                 "--junit", str(d / "junit.xml")])


def _trace(d: Path) -> Path:
    return d / "baseline" / "traces" / "short_step__analytic.parquet"


def test_a_fresh_baseline_meets_itself_with_the_fallback_tolerance(work, capsys):
    """Item 9: the traces are stored with round-trip precision, so a rerun meets even the fallback tolerance."""
    stored = pd.read_parquet(_trace(work))
    assert all(stored[c].dtype == np.float64 for c in stored.columns if c != "controller")
    capsys.readouterr()
    assert _regress(work) == 0, capsys.readouterr().out
    assert "2 of 2 cases within tolerance" in capsys.readouterr().out


@pytest.mark.slow
def test_deleted_traces_fail_every_case_naming_the_file(work, capsys):
    """Item 10: with the baseline's traces deleted nothing passes silently."""
    shutil.rmtree(work / "baseline" / "traces")
    capsys.readouterr()
    assert _regress(work) == 1
    out = capsys.readouterr().out
    assert "0 of 2 cases within tolerance" in out
    fails = [line for line in out.splitlines() if line.startswith("FAIL ")]
    assert len(fails) == 2 and all(str(_trace(work)) in f and "missing" in f for f in fails), out
    assert "MissingTrace" not in out and "Traceback" not in out
    junit = (work / "junit.xml").read_text()
    assert "no trace was compared" in junit


@pytest.mark.slow
def test_a_baseline_without_a_trace_entry_fails_the_case(work, capsys):
    """Item 10: a baseline.json that names no trace for a case that has one is not a pass either."""
    path = work / "baseline" / "baseline.json"
    doc = json.loads(path.read_text())
    doc["cases"]["short_step/analytic/ndi"]["trace"] = None
    path.write_text(json.dumps(doc))
    capsys.readouterr()
    assert _regress(work) == 1
    out = capsys.readouterr().out
    assert "FAIL short_step/analytic/ndi: trace: the baseline holds no trace of this case" in out
    assert "FAIL short_step/analytic/ndi+abc" not in out


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["parquet", "csv.gz"])
def test_a_truncated_trace_fails_its_cases_in_one_line_naming_the_file(work, capsys, kind):
    """Item 11: a truncated trace (the new Parquet or an older baseline's CSV.gz) is a failing case that names
    the file and what is wrong with it; the other checks of the case are still reported, no traceback."""
    path = _trace(work)
    if kind == "csv.gz":  # an older baseline: gzipped CSV, named so in baseline.json
        old = path.with_name("short_step__analytic.csv.gz")
        pd.read_parquet(path).to_csv(old, index=False, float_format="%.17g", compression="gzip")
        path.unlink()
        bj = work / "baseline" / "baseline.json"
        doc = json.loads(bj.read_text())
        for case in doc["cases"].values():
            case["trace"] = "traces/short_step__analytic.csv.gz"
        bj.write_text(json.dumps(doc))
        assert _regress(work) == 0  # the old format is read, and with 17 digits it is exact too
        path = old
    blob = path.read_bytes()
    path.write_bytes(blob[: len(blob) // 2])
    capsys.readouterr()
    assert _regress(work) == 1
    out = capsys.readouterr().out
    fails = [line for line in out.splitlines() if line.startswith("FAIL ")]
    assert len(fails) == 2 and all(f"{path}: unreadable" in f for f in fails), out


@pytest.mark.slow
def test_a_trace_that_lacks_a_controller_or_channel_fails_the_case(work, capsys):
    path = _trace(work)
    df = pd.read_parquet(path)
    df[df.controller == "ndi"].drop(columns="theta_deg").to_parquet(path, index=False)
    capsys.readouterr()
    assert _regress(work) == 1
    out = capsys.readouterr().out
    assert "FAIL short_step/analytic/ndi: trace:theta_deg: baseline 'absent', now 'present'" in out
    assert "FAIL short_step/analytic/ndi+abc: trace: " in out and "holds no trace of ndi+abc" in out


@pytest.mark.parametrize("damage", ["random bytes", "not json", "metrics a string", "a case not a mapping",
                                    "trace outside traces/", "format true", "id of another case"])
def test_a_damaged_baseline_json_is_one_line_and_exit_2(work, capsys, damage):
    """Item 12: random bytes or a damaged structure in baseline.json: one line naming the file, exit 2,
    before anything flies (no report written)."""
    path = work / "baseline" / "baseline.json"
    doc = json.loads(path.read_text())
    case = doc["cases"]["short_step/analytic/ndi"]
    if damage == "random bytes":
        path.write_bytes(np.random.default_rng(0).bytes(2000))
    elif damage == "not json":
        path.write_text(path.read_text()[:-40])
    else:
        if damage == "metrics a string":
            case["metrics"] = "jperf"
        elif damage == "a case not a mapping":
            doc["cases"]["short_step/analytic/ndi"] = [1, 2]
        elif damage == "trace outside traces/":
            case["trace"] = "../../etc/passwd"
        elif damage == "format true":
            doc["format"] = True
        elif damage == "id of another case":
            doc["cases"]["short_step/analytic/ndi"] = doc["cases"]["short_step/analytic/ndi+abc"]
        path.write_text(json.dumps(doc))
    capsys.readouterr()
    assert _regress(work) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"harness: error: {path}: "), err
    assert not (work / "out").exists()


def test_the_definition_hash_ignores_defaults_a_schema_gains_and_texts():
    """Item 13: the shipped baseline's note came from hashing the full dump: a field the schema gained
    since (``fidelity_tolerance: {}``) changed the hash of every shipped scenario."""
    base = parse_scenario(SCENARIO)

    class Grown(Scenario):  # the schema as a later version might have it: one more field with a default
        new_setting: float = 1.0

    assert definition_sha256(Grown.model_validate(SCENARIO)) == definition_sha256(base)
    spelt_out = parse_scenario({**SCENARIO, "seed": 0, "gains": {"ku": 0.2}, "description": "reworded"})
    assert definition_sha256(spelt_out) == definition_sha256(base)
    assert definition_sha256(parse_scenario({**SCENARIO, "gains": {"ku": 0.3}})) != definition_sha256(base)
    assert definition_sha256(parse_scenario({**SCENARIO, "duration_s": 2.5})) != definition_sha256(base)


@pytest.mark.slow
def test_no_definition_note_against_a_baseline_whose_hash_cannot_be_compared(work, capsys):
    """Item 13, as the shipped baseline has it: only the older full-dump ``definition_sha256``. A failure
    caused by the code (here, a changed aircraft coefficient) says nothing about the scenario; a changed
    scenario against a new baseline says so."""
    ac = yaml.safe_load((Path(__file__).parents[1] / "aircraft_models" / "data" / "cessna182.yaml").read_text())
    (work / "ac.yaml").write_text(yaml.safe_dump(ac))
    _write_suite(work, {**SCENARIO, "aircraft": str(work / "ac.yaml")})
    shutil.rmtree(work / "baseline")
    assert main(["regress", str(work / "suite.yaml"), "--baseline", str(work / "baseline"), "--update-baseline"]) == 0
    path = work / "baseline" / "baseline.json"
    doc = json.loads(path.read_text())
    assert all(c["scenario_sha256"] for c in doc["cases"].values())
    old = json.loads(json.dumps(doc))
    for c in old["cases"].values():  # as 45ccd95 wrote it: another hash under another key
        c["definition_sha256"] = "0" * 64
        del c["scenario_sha256"]
    path.write_text(json.dumps(old))
    ac["aero"]["Cm_alpha"] *= 1.1
    (work / "ac.yaml").write_text(yaml.safe_dump(ac))
    capsys.readouterr()
    assert _regress(work) == 1
    out = capsys.readouterr().out
    assert "FAIL short_step/analytic/ndi" in out and "scenario definition changed" not in out
    path.write_text(json.dumps(doc))
    assert _regress(work) == 1
    assert "scenario definition changed" not in capsys.readouterr().out  # the code (data) moved, not the scenario
    _write_suite(work, {**SCENARIO, "aircraft": str(work / "ac.yaml"), "gains": {"ku": 0.3}})
    assert _regress(work) == 1
    assert "scenario definition changed" in capsys.readouterr().out


def test_the_shipped_baseline_reads_with_its_traces():
    """The shipped baseline passes the checks of a read and its traces load, so the nightly regression
    compares against it (an older baseline's CSV.gz traces are read by the truncated-trace test above)."""
    shipped = Path(__file__).parents[1] / "regression" / "baseline"
    doc = read_baseline(shipped)
    traced = [c for c in doc["cases"].values() if c.get("trace")]
    assert traced and all(c["trace"].endswith(".parquet") for c in traced)
    trace = baseline_trace(shipped, traced[0]["trace"], traced[0]["controller"])
    assert {"t_s", *TRACE_CHANNELS} <= set(trace.columns) and len(trace) > 10
