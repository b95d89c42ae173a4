"""`harness falsify` (issue 24): the search finds a planted failure, the exported counterexample fails under
`harness run`, shrinking moves fewer parameters and still fails, the search space follows the campaign's
schema, discrete outcomes get their stated penalty, bad input is refused in one line (exit 2), outputs are
written whole or not at all, and a seed repeats a search exactly. All on the analytic plant, small budgets."""
import json
import math
import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest
import yaml

from harness.campaign.runner import CampaignError, Executor, load_campaign
from harness.cli.main import main
from harness.falsify.objective import PENALTY, UNMEASURED, robustness
from harness.falsify.search import falsify
from harness.falsify.space import search_space

# found, not imported: cma and optuna load only in the tests that search (each worker collects this module)
pytestmark = pytest.mark.skipif(find_spec("cma") is None or find_spec("optuna") is None,
                                reason="needs the [falsify] extra (cma, optuna)")

ROOT = Path(__file__).parents[1]
PLANTED = ROOT / "benchmarks" / "falsify" / "planted_thrust.yaml"
PLANTED_NARROW = ROOT / "benchmarks" / "falsify" / "planted_thrust_narrow.yaml"
ENGINE = ROOT / "scenarios" / "engine_fail.yaml"


def campaign_file(tmp_path: Path, dispersions: dict, name: str = "c.yaml", **fields) -> Path:
    doc = {"name": "engine_search", "scenario": str(ENGINE), "controllers": ["ndi+abc"], "samples": 10,
           "dispersions": dispersions, **fields}
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


@pytest.fixture(scope="module")
def inproc():
    with Executor("analytic", workers=0) as ex:
        yield ex


# ---------------------------------------------------------------- the search


@pytest.mark.parametrize("method", ["cmaes", "tpe"])
def test_search_finds_the_planted_failure_and_the_counterexample_fails_when_flown(method, inproc):
    """The planted region (thrust fraction under about 0.60 lost within the first seconds) is about 0.7% of the
    box; both searches find it well inside a budget of 60, and the failing sample fails when its scenario flies."""
    from harness.falsify.space import Candidates
    from harness.run import run_scenario

    c = load_campaign(PLANTED)
    s = falsify(c, "analytic", inproc, method=method, budget=60, seed=1, shrink_budget=0)
    assert s.falsified, f"{method} found no failure in 60 simulations (smallest margin {s.closest.margin:.3g})"
    ff = s.first_failure
    assert ff.margin < 0 and ff.values["failures.0.factor"] < 0.61
    outcome = run_scenario(Candidates.of(c, [ff.values], ff.simulation).scenario(ff.simulation, "analytic"))
    assert [r.verdict for r in outcome.runs] == ["fail"]


def test_tpe_finds_the_narrow_planted_failure_and_it_fails_when_flown(inproc):
    """The narrow planted region (thrust fraction 0.600-0.607 lost within the first 2.2 s, 0.1-0.2% of the box:
    uniform sampling needs 500-1100 simulations) is found by TPE well inside a budget of 60, and fails when flown."""
    from harness.falsify.space import Candidates
    from harness.run import run_scenario

    c = load_campaign(PLANTED_NARROW)
    s = falsify(c, "analytic", inproc, method="tpe", budget=60, seed=1, shrink_budget=0)
    assert s.falsified, f"tpe found no failure in 60 simulations (smallest margin {s.closest.margin:.3g})"
    ff = s.first_failure
    assert ff.values["failures.0.factor"] < 0.61 and ff.values["failures.0.after_s"] < 2.5
    outcome = run_scenario(Candidates.of(c, [ff.values], ff.simulation).scenario(ff.simulation, "analytic"))
    assert [r.verdict for r in outcome.runs] == ["fail"]


def test_the_benchmark_counts_a_trial_out_of_budget_as_censored():
    """bench_falsify's Kaplan-Meier median: a trial that ran out of budget is censored, not left out (the median
    over the falsified trials alone understates what a method needs); Monte Carlo is random search's draws on a
    uniform box."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_falsify", ROOT / "benchmarks" / "bench_falsify.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.km_median([3, 1, 2], 3) == 2  # nothing censored: the (lower) median
    assert bench.km_median([5, 10], 4) == 10  # two of four still unfalsified after 10: a half
    assert bench.km_median([5, 10, 12], 8) == math.inf  # five of eight never falsified: over the budget
    assert bench.same_draws_as_random(load_campaign(PLANTED))


def test_the_nominal_region_is_not_falsified_and_the_closest_is_reported(tmp_path, inproc):
    """A space that does not fail (a healthy engine, onset anywhere): no counterexample, a positive margin."""
    c = load_campaign(campaign_file(tmp_path, {"failures.0.factor": {"uniform": [0.8, 1.0]},
                                               "failures.0.after_s": {"uniform": [2, 15]}}))
    s = falsify(c, "analytic", inproc, method="random", budget=8, seed=0)
    assert not s.falsified and s.counterexample is None and s.shrunk is None
    assert s.simulations == 8 and s.closest.margin > 0


def test_a_seed_repeats_the_search_exactly_and_another_seed_does_not(inproc):
    c = load_campaign(PLANTED)
    runs = [falsify(c, "analytic", inproc, method="cmaes", budget=12, seed=seed, shrink_budget=0)
            for seed in (3, 3, 4)]
    trace = [[(e.values, e.margin) for e in s.history] for s in runs]
    assert trace[0] == trace[1]
    assert trace[0] != trace[2]


def test_worst_flies_the_whole_budget_for_the_worst_sample(inproc):
    c = load_campaign(PLANTED)
    s = falsify(c, "analytic", inproc, method="lhs", budget=24, seed=0, worst=True, shrink_budget=0)
    assert s.simulations == 24
    if s.falsified:
        assert s.counterexample.margin == min(e.margin for e in s.history)


def test_shrinking_puts_back_the_parameters_the_failure_does_not_need(tmp_path, inproc):
    """Three parameters moved at random, only the thrust fraction makes the engine-failure case fail: the shrunk
    counterexample moves fewer of them, each no further than the raw one, and still fails."""
    c = load_campaign(campaign_file(tmp_path, {
        "failures.0.factor": {"uniform": [0.4, 0.7]},         # under about 0.6 too little thrust (fails); nominal 0.66
        "initial_offset.U_fps": {"uniform": [-3, 3]},          # nominal 0 (the base's)
        "commands.0.size": {"uniform": [15.0, 17.0]},          # nominal 16.8 (the base's)
    }))
    s = falsify(c, "analytic", inproc, method="random", budget=16, seed=0, shrink_budget=30)
    assert s.falsified
    space = s.space
    raw = [v.path for v in space.variables if v.moved(s.counterexample.values[v.path]) > 0]
    shrunk = [v.path for v in space.variables if v.moved(s.shrunk.values[v.path]) > 0]
    assert len(raw) == 3 and len(shrunk) < len(raw)
    assert "failures.0.factor" in shrunk
    for v in space.variables:
        assert v.moved(s.shrunk.values[v.path]) <= v.moved(s.counterexample.values[v.path]) + 1e-12
    assert s.shrunk.robustness.falsified and s.shrunk.phase == "shrink"
    assert 0 < s.shrink_simulations <= 30


def test_a_failing_nominal_shrinks_to_the_nominal(tmp_path, inproc):
    """The base's thrust fraction (0.66) outside the box [0.4, 0.5]: the nominal is the box's centre, which fails,
    so the shrunk case moves nothing."""
    c = load_campaign(campaign_file(tmp_path, {"failures.0.factor": {"uniform": [0.4, 0.5]}}))
    s = falsify(c, "analytic", inproc, method="random", budget=4, seed=0)
    assert s.falsified and s.shrunk.values == s.space.nominal() and s.shrink_simulations == 1


# ---------------------------------------------------------------- the space and the objective


def test_the_space_follows_the_campaign_schema():
    space = search_space(load_campaign(ROOT / "campaigns" / "nominal.yaml"))
    by = {v.path: v for v in space.variables}
    assert "commands.1.size" not in by  # a follow is not searched
    assert (by["commands.0.size"].low, by["commands.0.size"].high) == (-15.0, 15.0)
    assert (by["initial_offset.U_fps"].low, by["initial_offset.U_fps"].high) == (-10.0, 10.0)  # truncation bounds
    assert by["initial_offset.U_fps"].nominal == 0  # the base scenario's value
    assert by["commands.0.size"].nominal == 10.0


def test_choice_is_categorical_and_an_unbounded_normal_ends_at_its_quantiles(tmp_path):
    c = load_campaign(campaign_file(tmp_path, {
        "ndi.inverse": {"choice": ["exact", "approximate"]},
        "initial_offset.W_fps": {"normal": {"mean": 0.0, "sigma": 1.0}},
        "gains.ku": {"constant": 0.25},
    }))
    space = search_space(c)
    by = {v.path: v for v in space.variables}
    assert by["ndi.inverse"].kind == "categorical" and by["ndi.inverse"].choices == ("exact", "approximate")
    assert by["ndi.inverse"].value(0.2) == "exact" and by["ndi.inverse"].value(0.9) == "approximate"
    assert by["initial_offset.W_fps"].low == pytest.approx(-3.0902, abs=1e-3)  # the 0.1% quantile
    assert space.held == {"gains.ku": 0.25} and "gains.ku" not in by


def test_a_campaign_with_nothing_to_search_is_refused(tmp_path):
    with pytest.raises(CampaignError, match="nothing to search"):
        search_space(load_campaign(campaign_file(tmp_path, {"gains.ku": {"constant": 0.25}})))


def _row(**kw):
    row = {"controller": "ndi", "status": "ok", "verdict": "pass", "metrics.x": 1.0,
           "criteria.status.passed": True, "criteria.status.margin_nd": math.nan,
           "criteria.a.passed": True, "criteria.a.margin_nd": 0.4,
           "criteria.b.passed": True, "criteria.b.margin_nd": 0.2}
    row.update(kw)
    return row


def test_the_objective_is_the_smallest_normalised_margin_with_stated_penalties():
    r = robustness([_row(), _row(controller="lqr", **{"criteria.a.margin_nd": 0.1})])
    assert (r.margin, r.controller, r.criterion, r.falsified) == (0.1, "lqr", "a", False)
    r = robustness([_row(verdict="fail", **{"criteria.b.passed": False, "criteria.b.margin_nd": -0.3})])
    assert (r.margin, r.criterion, r.falsified) == (-0.3, "b", True)
    # an undefined failing metric (NaN margin) and a run that did not end ok: the penalty
    r = robustness([_row(verdict="fail", **{"criteria.b.passed": False, "criteria.b.margin_nd": math.nan})])
    assert (r.margin, r.discrete, r.falsified) == (PENALTY, True, True)
    r = robustness([_row(status="diverged", verdict="fail", **{"criteria.status.passed": False})])
    assert r.margin == PENALTY and r.falsified
    # --criterion: that criterion alone
    assert robustness([_row()], "b").margin == 0.2
    # a sample that could not be flown is no failure of the controllers
    r = robustness([{"controller": "ndi", "status": "failed", "verdict": "fail", "reason": "TrimError: no trim"}])
    assert (r.margin, r.flown, r.falsified) == (UNMEASURED, False, False)


# ---------------------------------------------------------------- the command


@pytest.mark.slow
def test_the_command_writes_its_outputs_and_the_counterexample_fails_under_harness_run(tmp_path, capsys):
    out = tmp_path / "f"
    code = main(["falsify", str(PLANTED), "--budget", "60", "--method", "tpe", "--seed", "2", "--workers", "0",
                 "--shrink-budget", "10", "--out", str(out)])
    assert code == 1, capsys.readouterr()
    doc = json.loads((out / "falsify.json").read_text())
    assert doc["falsified"] is True and doc["simulations_to_first_failure"] <= 60
    assert doc["best_margin"] < 0 and doc["counterexample"]["values"].keys() == {"failures.0.factor",
                                                                                  "failures.0.after_s"}
    assert doc["counterexample"]["campaign"]["dispersions"]["failures.0.factor"] == {
        "constant": doc["counterexample"]["values"]["failures.0.factor"]}  # the campaign's own schema
    manifest = json.loads((out / ".harness-manifest.json").read_text())
    for name in ("counterexample.yaml", "counterexample_shrunk.yaml", "falsify.json", "report.html", "margin.png"):
        assert name in manifest["files"]
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64") == 3 and "src=\"http" not in html
    assert "thrust_scale failure: factor" in html and "onset time" in html  # the schema's labels, not only paths
    for name in ("counterexample.yaml", "counterexample_shrunk.yaml"):
        assert main(["run", str(out / name), "--out", str(tmp_path / name), "--no-plots"]) == 1


def test_a_failed_write_leaves_nothing_and_a_foreign_directory_is_refused(tmp_path, monkeypatch, capsys):
    import harness.falsify.report as report

    def broken(out, s):
        (out / "falsify.json").write_text("{")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report, "write_report", broken)
    out = tmp_path / "f"
    assert main(["falsify", str(PLANTED), "--budget", "2", "--workers", "0", "--out", str(out)]) == 2
    assert not out.exists()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    capsys.readouterr()
    assert main(["falsify", str(PLANTED), "--budget", "2", "--workers", "0", "--out", str(mine)]) == 2
    assert "notes.txt" in capsys.readouterr().err or (mine / "notes.txt").read_text() == "keep"
    assert (mine / "notes.txt").read_text() == "keep" and sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("argv, says", [
    (["--budget", "0"], "--budget 0"),
    (["--budget", "ten"], "--budget ten"),
    (["--budget", "5", "--method", "annealing"], "--method annealing"),
    (["--budget", "5", "--criterion", "nonsense_deg"], "--criterion nonsense_deg"),
    (["--budget", "5", "--controller", "lqr"], "--controller lqr"),
    (["--budget", "5", "--seed", "-1"], "--seed -1"),
    (["--budget", "5", "--batch", "9"], "--batch 9"),
])
def test_bad_input_is_one_line_naming_the_field(argv, says, tmp_path, capsys):
    assert main(["falsify", str(PLANTED), "--workers", "0", "--out", str(tmp_path / "f"), *argv]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "f").exists()


def test_a_box_reaching_an_invalid_scenario_is_refused_before_anything_flies(tmp_path, capsys):
    p = campaign_file(tmp_path, {"failures.0.factor": {"uniform": [-1.0, 0.9]}})
    assert main(["falsify", str(p), "--budget", "5", "--workers", "0", "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert "dispersions.failures.0.factor" in err and not (tmp_path / "f").exists()


def test_import_harness_and_harness_run_do_not_import_the_optimisers():
    code = ("import sys, harness\nfrom harness.cli.main import build_parser\nbuild_parser(['run', 'x.yaml'])\n"
            "print(' '.join(m for m in ('optuna', 'cma', 'harness.falsify.optimisers') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": ""}, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""


@pytest.mark.slow
def test_a_process_pool_flies_the_same_search_as_this_process(inproc):
    """The candidates go through the campaign executors: the pool's search is this process's, sample for sample."""
    c = load_campaign(PLANTED)
    here = falsify(c, "analytic", inproc, method="tpe", budget=6, seed=5, batch=2, shrink_budget=0)
    with Executor("analytic", workers=2) as pool:
        there = falsify(c, "analytic", pool, method="tpe", budget=6, seed=5, batch=2, shrink_budget=0)
    assert there.executor["kind"] == "process pool"
    assert [(e.values, e.margin) for e in here.history] == [(e.values, e.margin) for e in there.history]
