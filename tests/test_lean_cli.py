"""`harness --help` imports none of the heavy packages; each command imports what it uses."""
import subprocess
import sys
from pathlib import Path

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
