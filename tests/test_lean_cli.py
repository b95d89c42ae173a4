"""`harness --help` imports none of the heavy packages; each command imports what it uses."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
HEAVY = ("scipy", "pandas", "matplotlib", "torch", "jsbsim", "numba", "pyarrow", "dask")


def _imported_after(argv: list[str]) -> set[str]:
    code = ("import sys\nfrom harness.cli.main import main\ntry:\n    main(sys.argv[1:])\n"
            "except SystemExit:\n    pass\n"
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)")
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": ""}, timeout=120)
    return set(out.stderr.strip().splitlines()[-1].split()) if out.stderr.strip() else set()


def test_help_imports_no_heavy_package():
    assert _imported_after(["--help"]) == set()


@pytest.mark.slow
def test_a_command_imports_only_its_plugin():
    """`harness regress --help` registers regress alone: the campaign or training modules stay unimported."""
    code = ("import sys\nfrom harness.cli.main import main\ntry:\n    main(['regress', '--help'])\nexcept SystemExit:\n"
            "    pass\nprint(' '.join(m for m in ('harness.campaign.runner', 'harness.cli.train', 'harness.cli.fit') "
            "if m in sys.modules), file=sys.stderr)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": ""}, timeout=120)
    assert "usage: harness regress" in out.stdout
    assert out.stderr.strip().splitlines()[-1:] in ([], [""])


def test_run_writes_the_time_series_as_parquet_on_request(tmp_path):
    """`--format parquet` writes timeseries.parquet with the same table the CSV holds."""
    import yaml

    from harness.cli.main import main
    from harness.report.results import read_timeseries

    raw = yaml.safe_load((ROOT / "scenarios" / "velocity_step.yaml").read_text())
    raw.update(duration_s=2, controllers=["ndi"])
    for key in ("paper_jperf", "paper_notes"):
        raw.pop(key, None)
    sc = tmp_path / "s.yaml"
    sc.write_text(yaml.safe_dump(raw))
    for fmt in ("csv", "parquet"):
        main(["run", str(sc), "--out", str(tmp_path / fmt), "--no-plots", "--format", fmt])
        assert (tmp_path / fmt / f"timeseries.{fmt}").exists()
    a, b = read_timeseries(tmp_path / "csv"), read_timeseries(tmp_path / "parquet")
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == 201
    num = a.select_dtypes("number").columns
    assert (abs(a[num] - b[num]) <= 1e-8 * (1 + abs(b[num]))).all().all()  # CSV keeps 9 significant digits


def test_the_time_series_files_hold_the_table_timeseries_gives(tmp_path):
    """write_timeseries (pyarrow's writers, from the runs' arrays): the columns of timeseries() in its order,
    two runs with different telemetry one after the other, an empty CSV cell where a run logs no column;
    Parquet exact, CSV to 9 significant digits."""
    import math

    import numpy as np
    import pandas as pd
    import yaml

    from harness.report.results import _significant, timeseries, write_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario

    raw = yaml.safe_load((ROOT / "scenarios" / "velocity_step.yaml").read_text())
    raw.update(duration_s=1, controllers=["ndi", "snac_ndi+abc"])
    for key in ("paper_jperf", "paper_notes"):
        raw.pop(key, None)
    outcome = run_scenario(parse_scenario(raw), "analytic")
    ref = timeseries(outcome)
    assert ref["abc_w_velocity"].isna().any() and ref["abc_w_velocity"].notna().any()  # the bias weights: +abc only
    csv = pd.read_csv(write_timeseries(outcome, tmp_path / "t.csv", "csv"))
    pq = pd.read_parquet(write_timeseries(outcome, tmp_path / "t.parquet", "parquet"))
    num = [c for c in ref.columns if c != "controller"]
    for got in (csv, pq):
        assert list(got.columns) == list(ref.columns) and list(got["controller"]) == list(ref["controller"])
        assert (got[num].isna() == ref[num].isna()).all().all()
    assert np.array_equal(pq[num].to_numpy(), ref[num].to_numpy(), equal_nan=True)
    a, b = csv[num].to_numpy(), ref[num].to_numpy()
    assert np.nanmax(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)) <= 5e-9
    x = np.array([168.893773412, -4.33481845123e-05, 1e-300, 6.02214076e300, 0.0, -0.0, math.inf, math.nan, 0.1 + 0.2])
    y = _significant(x, 9)
    for v, w in zip(x[:6], y[:6]):
        assert len(repr(float(w)).split("e")[0].replace("-", "").replace(".", "").strip("0")) <= 9
        assert float(f"{v:.9g}") == w
    assert math.isinf(y[6]) and math.isnan(y[7]) and repr(float(y[8])) == "0.3"



def test_the_csv_in_chunks_on_two_threads_is_one_passes_bytes_and_the_rounding_numpys(tmp_path, monkeypatch):
    """_write_csv formats chunks of rows two at a time: the same bytes as pyarrow's writer in one pass, the header
    once; _significant's compiled pass gives numpy's formula's doubles bit for bit."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.csv as pcsv

    from harness.report import results

    table = pa.table({"controller": ["a,b"] * 40 + ["c"] * 3, "x": np.linspace(-1, 1, 43) ** 3,
                      "y": [None if i % 5 else 1.5 * i for i in range(43)]})
    pcsv.write_csv(table, tmp_path / "one.csv", pcsv.WriteOptions(batch_size=1 << 14))
    for chunk in (1, 7, 22, 1 << 16):
        monkeypatch.setattr(results, "CSV_CHUNK_ROWS", chunk)
        results._write_csv(table, tmp_path / "chunks.csv")
        assert (tmp_path / "chunks.csv").read_bytes() == (tmp_path / "one.csv").read_bytes()
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.standard_normal(50_000) * 10.0 ** rng.integers(-320, 308, 50_000),
                        rng.uniform(-1e3, 1e3, 50_000), [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, 1.5, 2.5]])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        a = np.abs(x)
        ok = np.isfinite(a) & (a > 0)
        k = 8 - np.floor(np.log10(np.where(ok, a, 1.0)))
        up, down = np.power(10.0, np.clip(k, 0, 308)), np.power(10.0, np.clip(-k, 0, 308))
        y = np.where(k >= 0, np.round(x * up) / up, np.round(x / down) * down)
    expected = np.where(ok & np.isfinite(y), y, x)
    assert np.array_equal(results._significant(x, 9).view(np.int64), expected.view(np.int64))


# ---------------------------------------------------------------- the lean default install (issue 26)

#: run first in a child interpreter: torch, and with ``BLOCK_DASK`` dask, import as if not installed (the
#: default install), and every attempt to import them is recorded in ``ATTEMPTS``
_BLOCKER = """
import sys
ATTEMPTS = []
BLOCKED = {blocked!r}
class _Absent:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in BLOCKED:
            ATTEMPTS.append(name)
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None
sys.meta_path.insert(0, _Absent())
for _m in [m for m in sys.modules if m.split('.')[0] in BLOCKED]:
    del sys.modules[_m]
"""


def _without(blocked: tuple[str, ...], body: str, tmp_path: Path) -> subprocess.CompletedProcess:
    """Run ``body`` in a child interpreter in which the packages ``blocked`` are not installed. It shares the
    suite's numba cache (the empty HOME would otherwise make it compile the whole core from cold)."""
    import numba

    import aircraft_models.jit  # noqa: F401  (sets numba's cache dir: <base>/<hash of the core>)

    numba_base = str(Path(numba.config.CACHE_DIR).parent)
    return subprocess.run([sys.executable, "-c", _BLOCKER.format(blocked=blocked) + body], capture_output=True,
                          text=True, cwd=tmp_path, timeout=600,
                          env={"PYTHONPATH": str(ROOT), "PATH": "", "HOME": str(tmp_path),
                               "NUMBA_CACHE_DIR": numba_base, "MPLBACKEND": "Agg",
                               "HARNESS_CACHE_DIR": str(tmp_path / "cache")})


@pytest.mark.slow
def test_flying_judging_campaigns_and_reports_need_no_torch(tmp_path):
    """`import harness`, `harness run` (with its plots) and `harness campaign` (with its report) work with
    torch absent, and none of them tries to import it: training is the one thing the [train] extra adds.
    (Exit 0, 1 or 3: a verdict may fail or be undetermined; an error would be 2.)"""
    import yaml

    raw = yaml.safe_load((ROOT / "scenarios" / "engine_fail.yaml").read_text())
    raw.update(duration_s=8, controllers=["ndi", "snac_ndi+abc"])  # the engine fails at 5 s
    for key in ("paper_jperf", "paper_notes"):
        raw.pop(key, None)
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(raw))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({
        "name": "lean", "scenario": "base.yaml", "samples": 2, "seed": 1,
        "dispersions": {"failures.0.factor": {"uniform": [0.5, 0.9]}}}))
    body = """
import harness
print("import", ATTEMPTS, "torch" in sys.modules)
from harness.cli.main import main
rc = main(["run", "base.yaml", "--out", "run"])
print("run", rc != 2, ATTEMPTS, "torch" in sys.modules)
rc = main(["campaign", "c.yaml", "--out", "camp", "--workers", "0"])
print("campaign", rc != 2, ATTEMPTS, "torch" in sys.modules)
"""
    out = _without(("torch",), body, tmp_path)
    lines = [line for line in out.stdout.splitlines() if line.startswith(("import ", "run ", "campaign "))]
    assert lines == ["import [] False", "run True [] False", "campaign True [] False"], out.stdout + out.stderr
    assert (tmp_path / "run" / "response.png").is_file() and (tmp_path / "run" / "summary.json").is_file()
    assert (tmp_path / "camp" / "results.parquet").is_file() and (tmp_path / "camp" / "report.html").is_file()


@pytest.mark.slow
def test_train_without_torch_names_the_train_extra_in_one_line(tmp_path):
    out = _without(("torch",), "from harness.cli.main import main\nsys.exit(main(['train', '--aircraft', "
                   "'cessna182', '--force', '--out-cache', 'cache']))", tmp_path)
    err = out.stderr.strip()
    assert out.returncode == 2, out.stdout + err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "[train]" in err and "pip install 'snac-ndi-harness[train]'" in err, err
    assert not (tmp_path / "cache").exists()


def test_importing_the_trainer_without_torch_names_the_train_extra(tmp_path):
    out = _without(("torch",), "import controllers.snac_training", tmp_path)
    assert out.returncode == 1 and "snac-ndi-harness[train]" in out.stderr.strip().splitlines()[-1], out.stderr


@pytest.mark.slow
def test_scheduler_without_dask_names_the_dask_extra_in_one_line(tmp_path):
    """The subprocess twin of test_campaign_reliability's: dask absent from the interpreter altogether."""
    import yaml

    raw = yaml.safe_load((ROOT / "scenarios" / "velocity_step.yaml").read_text())
    raw.update(duration_s=2, controllers=["ndi"])
    for key in ("paper_jperf", "paper_notes"):
        raw.pop(key, None)
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(raw))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({
        "name": "lean", "scenario": "base.yaml", "samples": 2, "seed": 1,
        "dispersions": {"initial_offset.U_fps": {"uniform": [-5, 5]}}}))
    out = _without(("dask", "distributed"), "from harness.cli.main import main\n"
                   "sys.exit(main(['campaign', 'c.yaml', '--out', 'camp', '--scheduler', 'local']))", tmp_path)
    err = out.stderr.strip()
    assert out.returncode == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "pip install 'snac-ndi-harness[dask]'" in err, err
    assert not (tmp_path / "camp").exists()


def test_scheduler_is_documented_with_the_dask_extra_wherever_it_appears():
    """Every --scheduler help text, and every doc that shows --scheduler or scheduler=, names [dask]."""
    import argparse

    from harness.cli.main import build_parser

    parser = build_parser(["campaign"]), build_parser(["falsify"])
    for p, cmd in zip(parser, ("campaign", "falsify")):
        sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction)).choices[cmd]
        helps = [a.help for a in sub._actions if "--scheduler" in a.option_strings]
        assert helps and all("[dask]" in h for h in helps), (cmd, helps)
    for doc in ("README.md", "docs/api.md", "docs/falsify.md"):
        text = (ROOT / doc).read_text()
        assert "--scheduler" in text or "scheduler=" in text, doc
        assert "snac-ndi-harness[dask]" in text, doc


def test_the_default_install_leaves_torch_to_the_train_and_test_extras():
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert not any(d.startswith("torch") for d in project["dependencies"])
    extras = project["optional-dependencies"]
    assert extras["train"] == ["torch>=2.4,<2.14"]
    assert "torch>=2.4,<2.14" in extras["test"]
    assert "snac-ndi-harness[train]" in (ROOT / "README.md").read_text()
