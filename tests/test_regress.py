"""``harness regress``: a suite flown against a baseline it wrote passes; a changed gain or model
coefficient fails and the JUnit report names what moved; another-version baseline is reported;
bad input exits 2 with nothing written."""
import functools
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pandas as pd
import pytest
import yaml

from harness.cli.main import main
from harness.scenario import load_scenario

ROOT = Path(__file__).parents[1]
SCENARIO = {"name": "short_step", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
            "duration_s": 4.0, "dt_s": 0.01, "commands": [{"channel": "U", "time_s": 0.5, "size": 5.0}],
            "controllers": ["ndi", "ndi+abc"]}
TOLERANCES = {"metrics": {"*": {"abs": 1e-6, "rel": 1e-3}},
              "traces": {"U_fps": {"abs": 0.01}, "theta_deg": {"abs": 0.005}, "thrust_lbf": {"abs": 0.1}}}


def _suite(tmp_path: Path, scenario: dict = SCENARIO, plants=("analytic",), **extra) -> Path:
    (tmp_path / "short_step.yaml").write_text(yaml.safe_dump(scenario))
    suite = {"name": "t", "plants": list(plants), "decimate": 10, "tolerances": TOLERANCES,
             "scenarios": [{"scenario": "short_step.yaml"}], **extra}
    path = tmp_path / "suite.yaml"
    path.write_text(yaml.safe_dump(suite))
    return path


def _regress(tmp_path: Path, suite: Path, *extra: str) -> tuple[int, ET.Element | None]:
    junit = tmp_path / "junit.xml"
    rc = main(["regress", str(suite), "--baseline", str(tmp_path / "baseline"), "--out", str(tmp_path / "out"),
               "--junit", str(junit), *extra])
    return rc, (ET.parse(junit).getroot() if junit.exists() else None)


@pytest.fixture
def campaigns_in_this_process(monkeypatch):
    """The suite's campaign entries flown in this process (``run_campaign(..., workers=0)``): the rows a process
    pool gives (tests/test_campaign.py), without starting a pool of processes for every entry."""
    import harness.campaign.runner as runner

    monkeypatch.setattr(runner, "run_campaign", functools.partial(runner.run_campaign, workers=0))


def _failures(junit: ET.Element) -> dict[str, str]:
    return {f"{tc.get('classname')}/{tc.get('name')}": tc.find("failure").text
            for tc in junit.iter("testcase") if tc.find("failure") is not None}


def test_passes_against_the_baseline_it_just_wrote(tmp_path):
    suite = _suite(tmp_path)
    assert _regress(tmp_path, suite, "--update-baseline")[0] == 0
    base = json.loads((tmp_path / "baseline" / "baseline.json").read_text())
    assert set(base["cases"]) == {"short_step/analytic/ndi", "short_step/analytic/ndi+abc"}
    assert {"numpy", "jsbsim", "git_commit"} <= set(base["versions"])
    trace = pd.read_parquet(tmp_path / "baseline" / "traces" / "short_step__analytic.parquet")
    assert len(trace) == 2 * 41  # 401 samples, every 10th
    rc, junit = _regress(tmp_path, suite)
    assert rc == 0
    cases = [(tc.get("classname"), tc.get("name")) for tc in junit.iter("testcase")]
    assert ("t.short_step.analytic", "ndi") in cases and ("t.short_step.analytic", "ndi+abc") in cases
    assert not _failures(junit)
    assert (tmp_path / "out" / "report.html").read_text().startswith("<!doctype html>")
    _suite(tmp_path, {**SCENARIO, "controllers": ["ndi"]})  # a controller dropped from the scenario
    rc, junit = _regress(tmp_path, suite)
    assert rc == 1
    assert "case: baseline 'in the baseline', now 'not flown'" in _failures(junit)["t.short_step.analytic/ndi+abc"]


@pytest.mark.slow
@pytest.mark.parametrize("change", ["gain", "coefficient"])
def test_a_changed_gain_or_model_coefficient_is_a_regression_named_in_the_junit(tmp_path, change):
    aircraft = yaml.safe_load((ROOT / "aircraft_models" / "data" / "cessna182.yaml").read_text())
    (tmp_path / "ac.yaml").write_text(yaml.safe_dump(aircraft))
    scenario = {**SCENARIO, "aircraft": str(tmp_path / "ac.yaml")}
    suite = _suite(tmp_path, scenario)
    assert _regress(tmp_path, suite, "--update-baseline")[0] == 0
    if change == "gain":  # a temporary copy of the scenario with another velocity gain
        _suite(tmp_path, {**scenario, "gains": {"ku": 0.3, "kq": 1.0, "ktheta": 2.0}})
    else:  # a temporary copy of the aircraft with a 10% stiffer Cm_alpha
        aircraft["aero"]["Cm_alpha"] *= 1.1
        (tmp_path / "ac.yaml").write_text(yaml.safe_dump(aircraft))
    rc, junit = _regress(tmp_path, suite)
    assert rc == 1
    failures = _failures(junit)
    assert "t.short_step.analytic/ndi" in failures
    text = failures["t.short_step.analytic/ndi"]
    moved = re.findall(r"^([\w:.]+): baseline ([-\d.e+]+), now ([-\d.e+]+).*tolerance ([-\d.e+]+)\)$", text, re.M)
    names = {m[0] for m in moved}
    assert "jperf" in names and any(n.startswith("trace:") for n in names), text
    for name, base, now, tol in moved:  # every failure names baseline, value and tolerance, and is over it
        assert abs(float(now) - float(base)) > float(tol) * 0.999, (name, base, now, tol)
    assert ("scenario definition changed" in text) == (change == "gain")  # an input changed, not the code
    assert "ndi overlay" in (tmp_path / "out" / "report.html").read_text()


def test_a_baseline_of_other_versions_is_reported_with_the_differences(tmp_path, capsys):
    suite = _suite(tmp_path)
    assert _regress(tmp_path, suite, "--update-baseline")[0] == 0
    path = tmp_path / "baseline" / "baseline.json"
    base = json.loads(path.read_text())
    base["versions"].update(jsbsim="1.2.0", numpy="1.26.0")
    path.write_text(json.dumps(base))
    capsys.readouterr()
    rc, junit = _regress(tmp_path, suite)
    out = capsys.readouterr().out
    assert rc == 1
    assert "VERSION MISMATCH" in out and "jsbsim: baseline 1.2.0" in out and "numpy: baseline 1.26.0" in out
    mismatch = [tc.find("failure") for tc in junit.iter("testcase") if tc.get("name") == "versions"][0]
    assert mismatch.get("type") == "VersionMismatch" and "jsbsim: baseline 1.2.0" in mismatch.get("message")
    assert len(_failures(junit)) == 1  # the cases themselves are still within tolerance
    rc, _ = _regress(tmp_path, suite, "--accept-versions")
    assert rc == 0 and "accepted" in capsys.readouterr().out


def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys):
    suite = _suite(tmp_path)
    assert _regress(tmp_path, tmp_path / "missing.yaml")[0] == 2
    assert _regress(tmp_path, suite)[0] == 2  # no baseline yet
    assert "no baseline here" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"name": "t", "scenarios": [{"scenario": "short_step.yaml", "tolerance": {}}]}))
    assert _regress(tmp_path, bad)[0] == 2
    assert "scenarios.0.tolerance: unknown key" in capsys.readouterr().err
    bad.write_text(yaml.safe_dump({"name": "t", "tolerances": {"metrics": {"jperf": {"rel": -1}}},
                                   "scenarios": [{"scenario": "short_step.yaml"}]}))
    assert _regress(tmp_path, bad)[0] == 2
    assert "tolerances.metrics.jperf.rel" in capsys.readouterr().err
    assert _regress(tmp_path, suite, "--update-baseline", "--only", "nope")[0] == 2
    assert not (tmp_path / "out").exists() and not (tmp_path / "baseline").exists()
    (tmp_path / "baseline").mkdir()
    (tmp_path / "baseline" / "mine.txt").write_text("not a baseline")
    assert _regress(tmp_path, suite, "--update-baseline")[0] == 2  # never overwrites what it did not write
    assert (tmp_path / "baseline" / "mine.txt").exists() and "refusing" in capsys.readouterr().err


@pytest.mark.slow
def test_campaign_entries_are_summarised_per_controller(tmp_path, campaigns_in_this_process):
    """A campaign entry flies through harness.campaign.runner.run_campaign and is summarised per controller;
    a change to the campaign's base scenario (a controller gain) is a regression naming the metric."""
    base = {**SCENARIO, "duration_s": 2.0, "controllers": ["ndi"]}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(
        {"name": "c", "scenario": "base.yaml", "samples": 3, "seed": 1,
         "dispersions": {"commands.0.size": {"uniform": [2.0, 6.0]}}}))
    suite = _suite(tmp_path, campaigns=[{"campaign": "c.yaml"}])
    assert _regress(tmp_path, suite, "--update-baseline")[0] == 0
    cases = json.loads((tmp_path / "baseline" / "baseline.json").read_text())["cases"]
    assert "c/analytic/ndi" in cases and "jperf.mean" in cases["c/analytic/ndi"]["metrics"]
    assert _regress(tmp_path, suite)[0] == 0
    (tmp_path / "base.yaml").write_text(yaml.safe_dump({**base, "gains": {"ku": 0.4, "kq": 1.0, "ktheta": 2.0}}))
    rc, junit = _regress(tmp_path, suite)
    assert rc == 1 and "jperf.mean" in _failures(junit)["t.c.analytic/ndi"]


@pytest.mark.slow
@pytest.mark.jsbsim
def test_jsbsim_cases_pass_against_their_baseline(tmp_path):
    suite = _suite(tmp_path, {**SCENARIO, "duration_s": 2.0, "controllers": ["ndi"]}, plants=("analytic", "jsbsim"))
    assert _regress(tmp_path, suite, "--update-baseline")[0] == 0
    rc, junit = _regress(tmp_path, suite, "--plant", "jsbsim")
    assert rc == 0
    assert [tc.get("classname") for tc in junit.iter("testcase")][1:] == ["t.short_step.jsbsim"]


def test_the_nightly_suite_flies_every_paper_scenario_on_both_plants_and_the_baseline_covers_it():
    from harness.studies.regress import load_suite

    _, entries = load_suite(ROOT / "regression" / "nightly.yaml")
    paper = {load_scenario(p).name for p in (ROOT / "scenarios").glob("*.yaml") if load_scenario(p).paper_jperf}
    assert paper <= {e.name for e in entries}
    assert all(set(e.plants) == {"analytic", "jsbsim"} for e in entries if e.name in paper)
    base = json.loads((ROOT / "regression" / "baseline" / "baseline.json").read_text())
    wanted = {f"{e.name}/{p}/{c}" for e in entries if e.kind == "scenario" for p in e.plants
              for c in e.scenario.controllers}
    campaigns = {f"{e.name}/{p}/" for e in entries if e.kind == "campaign" for p in e.plants}
    assert campaigns, "the nightly suite flies seeded campaigns"
    assert wanted <= set(base["cases"])
    for prefix in campaigns:  # one case per controller of every campaign and plant
        assert any(k.startswith(prefix) for k in base["cases"]), prefix
    assert all(k in wanted or any(k.startswith(c) for c in campaigns) for k in base["cases"])
    assert base["versions"]["jsbsim"].startswith("1.3.")  # the pyproject pin: jsbsim>=1.3,<1.4
    assert "jsbsim>=1.3,<1.4" in (ROOT / "pyproject.toml").read_text()
    size = sum(p.stat().st_size for p in (ROOT / "regression" / "baseline").rglob("*") if p.is_file())
    assert size < 3_000_000  # metrics and decimated traces: small enough to live in the repository (2.2 MB)


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["analytic", pytest.param("jsbsim", marks=pytest.mark.jsbsim)])
def test_the_shipped_baseline_passes(tmp_path, plant, campaigns_in_this_process):
    """Every case of the nightly suite within tolerance of the shipped baseline, one plant a test (each about
    half of the work, so that pytest-xdist spreads them). Other jsbsim or numpy versions than the baseline's
    are accepted here (the nightly workflow reports them as failures)."""
    rc = main(["regress", str(ROOT / "regression" / "nightly.yaml"),
               "--baseline", str(ROOT / "regression" / "baseline"), "--plant", plant,
               "--out", str(tmp_path / "out"), "--junit", str(tmp_path / "junit.xml"), "--accept-versions"])
    junit = ET.parse(tmp_path / "junit.xml").getroot()
    assert rc == 0, _failures(junit)
    baseline = json.loads((ROOT / "regression" / "baseline" / "baseline.json").read_text())["cases"]
    judged = {f"{tc.get('classname').split('.')[1]}/{plant}/{tc.get('name')}" for tc in junit.iter("testcase")
              if tc.get("classname").endswith(f".{plant}")}
    assert judged == {k for k in baseline if k.split("/")[1] == plant}  # every case of this plant, none skipped
