"""The public Python API (docs/api.md): its example runs as written, its tables say what the runs say,
``import harness`` stays light, and the public modules declare ``__all__`` with documented names."""
from __future__ import annotations

import ast
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import harness
from harness.judge.verdicts import judge, scenario_criteria
from harness.loop.simulate import RunResult
from harness.run import ScenarioOutcome

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "api.md"
#: what neither ``import harness`` nor flying the analytic plant may import
HEAVY = ("torch", "jsbsim", "matplotlib", "dask")
#: modules no user imports from: the entry point of ``python -m harness``, and the compiled loops and the
#: compiled controller state, flown through :func:`harness.loop.simulate.simulate` (being reshaped, issue 18 item 1)
NOT_PUBLIC = {"harness/__main__.py", "harness/loop/fastloop.py", "harness/loop/jsbloop.py", "controllers/compiled.py"}
#: whole files in the SNAC critics' fingerprint (controllers.snac.FINGERPRINT_SOURCES): an ``__all__`` line there
#: is a top-level statement of the model code and would refuse every shipped critic until retrained
FINGERPRINTED = {"aircraft_models/atmosphere.py"}
#: dead names issue 18 item 3 removes, left undocumented so that its change merges cleanly
DEAD = {"harness/judge/verdicts.py: Criterion.describe"}


def doc_blocks() -> list[str]:
    """The ```python blocks of docs/api.md, in order."""
    return re.findall(r"^```python\n(.*?)^```$", DOC.read_text(encoding="utf-8"), flags=re.S | re.M)


#: run in the same namespace after the blocks: what they must have produced
CHECKS = r'''
import math
import pandas as pd
from pathlib import Path

# scenarios: loaded by name, shortened and validated; a refused change names the field
assert "engine_fail" in harness.shipped_scenarios()
assert sc.duration_s == 40 and short.duration_s == 10 and short.controllers == ["ndi+abc", "snac_ndi+abc"]
assert set(short.paper_jperf) == {"ndi+abc", "snac_ndi+abc"}
assert "failures.0.after_s" in refused, refused

# the flight: every controller, the whole 10 s at dt 0.01
assert [r.controller for r in outcome.runs] == short.controllers
assert all(r.status == "ok" and len(r.t) == 1001 for r in outcome.runs)

# overview: one row per run, what the runs hold
assert list(overview["controller"]) == short.controllers
for r, row in zip(outcome.runs, overview.itertuples()):
    assert row.status == r.status and row.verdict == r.verdict and row.plant == "analytic"
    assert row.verdict_reason == r.verdict_reason
    assert row.jperf == r.info["jperf"] and row.paper_jperf == short.paper_jperf[r.controller]

# verdicts: status first, each run's verdict is "no criterion failed", the entries are the runs'
for r in outcome.runs:
    rows = table[table["controller"] == r.controller]
    assert rows["criterion"].iloc[0] == "status" and rows["value"].iloc[0] == "ok"
    assert list(rows["criterion"]) == list(r.criteria)
    assert r.verdict == ("fail" if rows["passed"].eq(False).any() else
                         "undetermined" if any(e.get("undetermined") for e in r.criteria.values()) else "pass")
    assert (rows["verdict_reason"] == r.verdict_reason).all()
    for crit in rows.itertuples():
        e = r.criteria[crit.criterion]
        assert (crit.passed is pd.NA) == (e["passed"] is None)
        if e["margin"] is not None:
            assert crit.margin == e["margin"]
            lim = e["limit"]
            assert (math.isnan(crit.max) if "max" not in lim else crit.max == lim["max"])
assert len(failed) == sum(e["passed"] is False for r in outcome.runs for e in r.criteria.values())
# the 10 s run ends before the velocity step could settle within 30 s: undetermined, with a note
assert set(open_["criterion"]) >= {"settling_time_U_s"} and open_["note"].str.startswith("undetermined").all()
assert closest["margin"].is_monotonic_increasing and len(closest) == 5

# the time series: one row per run and step, the controller's telemetry beside the channels
assert len(ts) == 2 * 1001 and list(ts.columns[:2]) == ["controller", "t_s"]
assert snac["t_s"].iloc[-1] == 10.0 and snac["ku"].notna().all()
assert abs(snac["U_ref_fps"].iloc[-1] - snac["U_ref_fps"].iloc[0] - 16.8) < 1e-9  # the commanded step

# the written directory reads back to the same tables
assert (written / "summary.json").is_file() and not list(written.glob("*.png"))
pd.testing.assert_frame_equal(harness.verdicts(written), table)
pd.testing.assert_frame_equal(harness.overview(written), overview)
pd.testing.assert_frame_equal(harness.metrics(written), harness.metrics(outcome))
back = harness.read_timeseries(written)
assert back.shape == ts.shape and (back["U_fps"] - ts["U_fps"]).abs().max() < 1e-6

# the campaign: 4 samples x 2 controllers, written, read back equal, the sample a valid scenario
assert harness.load_scenario("engine_fail_10s.yaml") == short
assert len(results) == 8 and sorted(set(results["sample"])) == [0, 1, 2, 3]
assert results["failures.0.factor"].between(0.5, 0.9).all() and (results["status"] == "ok").all()
for f in ("results.parquet", "campaign.json", "report.html", "report.md"):
    assert (Path("runs/thrust_tiny") / f).is_file(), f
pd.testing.assert_frame_equal(again, results)
rates = harness.pass_rates(results)
assert list(rates["controller"]) == short.controllers and (rates["samples"] == 4).all()
assert list(rates["passed"]) == [int((results[results["controller"] == c]["verdict"] == "pass").sum())
                                 for c in short.controllers]
assert sample2.failures[0].factor == results[results["sample"] == 2]["failures.0.factor"].iloc[0]
assert sample2.duration_s == 10 and sample2.controllers == short.controllers

# nothing heavy until the campaign's report ran, but the matplotlib python-control imports itself: every judged
# run's stability margins (harness.analysis) are python-control's
flown = next(i for i, b in enumerate(BLOCKS) if "run_scenario(" in b)
written_at = next(i for i, b in enumerate(BLOCKS) if "write_results(" in b)
assert all(not HEAVY_AFTER[i] for i in range(flown)), HEAVY_AFTER
assert all(set(HEAVY_AFTER[i]) <= {"matplotlib"} for i in range(written_at + 1)), HEAVY_AFTER
assert flown < written_at
print("checked")
'''


@pytest.mark.slow  # a fresh interpreter, a flight, a campaign on a worker process and its report: 15-45 s
def test_the_docs_example_runs_in_order_from_an_empty_folder(tmp_path):
    """Every ```python block of docs/api.md, executed in order in one namespace in a fresh interpreter whose
    working directory is an empty folder; then what they produced is checked."""
    blocks = doc_blocks()
    assert len(blocks) >= 6, "docs/api.md lost its example"
    driver = (
        "import json, sys\n"
        f"BLOCKS = json.loads({json.dumps(json.dumps(blocks))})\n"
        f"HEAVY = {HEAVY!r}\n"
        "HEAVY_AFTER = []\n"
        "ns = {'__name__': '__main__'}\n"
        "for i, block in enumerate(BLOCKS):\n"
        "    exec(compile(block, f'docs/api.md block {i + 1}', 'exec'), ns)\n"
        "    HEAVY_AFTER.append(sorted(m for m in HEAVY if m in sys.modules))\n"
        "ns.update(BLOCKS=BLOCKS, HEAVY_AFTER=HEAVY_AFTER)\n"
        f"exec(compile({CHECKS!r}, 'checks', 'exec'), ns)\n"
    )
    out = subprocess.run([sys.executable, "-c", driver], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600, env={"PYTHONPATH": str(ROOT), "PATH": "", "HOME": str(Path.home())})
    assert out.returncode == 0 and out.stdout.strip().endswith("checked"), out.stderr[-4000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["engine_fail_10s.yaml", "runs", "thrust_tiny.yaml"]


@pytest.mark.slow
def test_import_harness_is_light_and_its_names_resolve():
    """``import harness`` loads none of numpy, pandas, numba or the heavy packages; resolving every public name
    (importing its module) loads none of torch, jsbsim, matplotlib or dask."""
    code = ("import sys\nimport harness\n"
            "light = [m for m in ('numpy', 'pandas', 'pydantic', 'numba', 'scipy') + HEAVY if m in sys.modules]\n"
            "for name in harness.__all__:\n    getattr(harness, name)\n"
            "print(light, [m for m in HEAVY if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", f"HEAVY = {HEAVY!r}\n{code}"], capture_output=True, text=True,
                         cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": ""}, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[] []"


def test_every_public_name_is_its_homes_and_documented():
    for name in harness.__all__:
        obj = getattr(harness, name)
        assert obj.__doc__, name
        assert name in getattr(sys.modules[obj.__module__], "__all__", ()), f"{name}: not in {obj.__module__}.__all__"
    assert set(harness.__all__) <= set(dir(harness))
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        harness.no_such_name  # noqa: B018


def test_scenario_with_validates_and_round_trips(tmp_path):
    for name in harness.shipped_scenarios():
        sc = harness.load_scenario(name)
        assert harness.scenario_with(sc) == sc, name
        path = harness.save_scenario(sc, tmp_path / f"{name}.yaml")
        assert harness.load_scenario(path) == sc, name
    sc = harness.load_scenario("engine_fail")
    with pytest.raises(FileExistsError):
        harness.save_scenario(sc, tmp_path / "engine_fail.yaml")
    harness.save_scenario(sc, tmp_path / "engine_fail.yaml", overwrite=True)
    changed = harness.scenario_with(sc, trim={"airspeed_fps": 150.0, "altitude_ft": 2000}, controllers=["ndi"])
    assert changed.trim.airspeed_fps == 150.0 and changed.paper_jperf == {} and changed.paper_notes == {}
    assert sc.trim.airspeed_fps == 168.9 and len(sc.controllers) == 5  # the original is untouched
    with pytest.raises(harness.ScenarioError, match="durations: unknown key"):
        harness.scenario_with(sc, durations=10)
    with pytest.raises(harness.ScenarioError, match="duration_s"):
        harness.scenario_with(sc, duration_s=-1)
    with pytest.raises(harness.ScenarioError, match="paper_jperf names controllers not flown"):
        harness.scenario_with(sc, controllers=["ndi"], paper_jperf={"ndi+abc": 1.0})


def _outcome(status: str, metrics: dict[str, float]) -> ScenarioOutcome:
    """An outcome of one run judged as run_scenario judges it, without flying."""
    sc = harness.scenario_with(harness.load_scenario("velocity_step"), controllers=["ndi"],
                               criteria={"overshoot_U_pct": {"max": 50.0}, "settling_time_theta_s": {}})
    r = RunResult("ndi", "analytic", np.zeros(0), {}, {}, status, "why", 3.0,
                  info={"jperf": math.nan, "j_normalised": 2.0})
    r.metrics = metrics
    r.criteria, r.verdict = judge(status, metrics, scenario_criteria(sc.criteria))
    trim = harness.trim_level_flight(harness.load_aircraft("cessna182"), 168.9, 1000)
    return ScenarioOutcome(sc, trim, trim, [r])


def test_verdicts_table_of_a_judged_run():
    out = _outcome("diverged", {"overshoot_U_pct": 40.0, "max_load_factor_g": 4.0, "min_load_factor_g": math.nan})
    v = harness.verdicts(out).set_index("criterion")
    assert list(v.index) == ["status", "settling_time_theta_s", "overshoot_U_pct", "max_load_factor_g",
                             "min_load_factor_g"]  # reporting order; only the metrics the run has, and the waived
    assert v["passed"].tolist() == [False, pd.NA, True, False, False]
    assert v.loc["status", "value"] == "diverged" and v.loc["status", "source"] == "default"
    o = v.loc["overshoot_U_pct"]
    assert (o["value"], o["max"], o["margin"], o["source"], o["loosened"]) == (40.0, 50.0, 10.0, "scenario", True)
    assert math.isnan(o["min"])
    m = v.loc["max_load_factor_g"]
    assert m["margin"] == pytest.approx(-0.2) and m["source"] == "default" and m["loosened"] is pd.NA
    n = v.loc["min_load_factor_g"]  # undefined fails
    assert math.isnan(n["value"]) and math.isnan(n["margin"]) and n["min"] == -1.52 and math.isnan(n["max"])
    assert v.loc["settling_time_theta_s", "note"] == "waived by the scenario"
    ov = harness.overview(out)
    assert ov.loc[0, "verdict"] == "fail" and ov.loc[0, "status"] == "diverged" and ov.loc[0, "reason"] == "why"
    assert ov.loc[0, "failing_criteria"] == "status, max_load_factor_g, min_load_factor_g"
    assert math.isnan(ov.loc[0, "jperf"]) and ov.loc[0, "j_normalised"] == 2.0 and ov.loc[0, "t_end_s"] == 3.0
    mt = harness.metrics(out)
    assert list(mt.columns) == ["controller", "max_load_factor_g", "min_load_factor_g", "overshoot_U_pct"]


def test_campaign_results_refuses_a_directory_without_results(tmp_path):
    with pytest.raises(FileNotFoundError, match="no results.parquet"):
        harness.campaign_results(tmp_path)


# ---------------------------------------------------------------- __all__ and docstrings, read from the source

def _public_modules() -> list[Path]:
    out = []
    for pkg in ("harness", "controllers", "aircraft_models"):
        for p in sorted((ROOT / pkg).rglob("*.py")):
            rel = p.relative_to(ROOT).as_posix()
            body = ast.parse(p.read_text()).body
            empty = all(isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant) for n in body)
            if rel in NOT_PUBLIC | FINGERPRINTED or empty:
                continue  # not public, or empty (a docstring at most)
            out.append(p)
    return out


def _declared_all(tree: ast.Module) -> list[str] | None:
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) \
            else []
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets) and node.value is not None:
            return list(ast.literal_eval(node.value))
    return None


@pytest.mark.slow
def test_every_public_module_declares_all_and_documents_what_it_lists():
    """Each module of harness, controllers and aircraft_models names its public API in ``__all__`` (no private
    name in it); every function and class it defines and lists has a docstring, and so has every public method
    of such a class."""
    problems = []
    for p in _public_modules():
        rel = p.relative_to(ROOT).as_posix()
        tree = ast.parse(p.read_text())
        names = _declared_all(tree)
        if names is None:
            problems.append(f"{rel}: no __all__")
            continue
        problems += [f"{rel}: private name {n!r} in __all__" for n in names if n.startswith("_")]
        problems += [f"{rel}: {n!r} twice in __all__" for n in set(names) if names.count(n) > 1]
        defs = {n.name: n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))}
        for name in names:
            node = defs.get(name)
            if node is None:
                continue  # a constant or a re-export: documented where it is defined (ruff F822: it exists)
            if ast.get_docstring(node) is None:
                problems.append(f"{rel}: {name} has no docstring")
            if isinstance(node, ast.ClassDef):
                problems += [f"{rel}: {name}.{m.name} has no docstring" for m in node.body
                             if isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef)) and not m.name.startswith("_")
                             and ast.get_docstring(m) is None and f"{rel}: {name}.{m.name}" not in DEAD]
    assert not problems, "\n".join(problems)


def test_the_readme_links_the_api():
    assert "docs/api.md" in (ROOT / "README.md").read_text(encoding="utf-8")
