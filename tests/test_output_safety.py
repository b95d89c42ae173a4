"""Results are never lost: foreign files kept, atomic replacement, concurrent runs, signals.

| test | what it guards |
|---|---|
| foreign_* / file_* / nonempty_* | the tool refuses, before flying, any path holding what it did not write |
| replace_* | an earlier result of ours is replaced whole; a kill between the two renames is repaired |
| stale_* | a killed run's staging directory is removed, a look-alike of the user's is kept |
| concurrent_* | two processes on one --out: one complete result, one clear refusal |
| signal_* | SIGINT/SIGTERM mid-run: 130/143, one line, no temp folder, old result intact |
| strict_json_* | no NaN/Infinity tokens in any JSON written |
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from harness.cli.main import main
from harness.report import output
from harness.report.output import MANIFEST, OutputError, StagedOutput, atomic_dir, strict_json

ROOT = Path(__file__).parents[1]
MINI = {"name": "mini", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
        "duration_s": 1.0, "dt_s": 0.01, "controllers": ["ndi"], "initial_offset": {"U_fps": 5.0}}


def _scenario(tmp_path, **changes) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump({**MINI, **changes}))
    return p


def _result(out: Path, text: str) -> None:
    with atomic_dir(out, command=["test"]) as tmp:
        (tmp / "a.txt").write_text(text)
        (tmp / "sub").mkdir()
        (tmp / "sub" / "b.txt").write_text(text)


def _complete(out: Path, text: str) -> bool:
    return ((out / "a.txt").read_text() == text and (out / "sub" / "b.txt").read_text() == text
            and json.loads((out / MANIFEST).read_text())["files"] == ["a.txt", "sub/b.txt"])


def _siblings(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name != out.name)


def _no_flight(monkeypatch):
    import harness.run
    import harness.studies.fidelity
    import harness.studies.reproduce

    def fly(*a, **k):
        raise AssertionError("flown although the output location was refused")
    for module in (harness.run, harness.studies.reproduce, harness.studies.fidelity):  # each binds its own name
        monkeypatch.setattr(module, "run_scenario", fly)


# -- refusals, before anything is flown ------------------------------------------------------

def test_foreign_file_in_out_is_kept_and_refused_before_flying(tmp_path, capsys, monkeypatch):
    out = tmp_path / "res"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work")
    _no_flight(monkeypatch)
    assert main(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "did not write" in err, err
    assert [p.name for p in out.iterdir()] == ["thesis.tex"] and (out / "thesis.tex").read_text() == "years of work"
    assert _siblings(out) == ["s.yaml"]


def test_foreign_file_added_to_our_result_is_kept(tmp_path):
    out = tmp_path / "res"
    _result(out, "old")
    (out / "sub" / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="notes.txt"):
        StagedOutput(out)
    assert (out / "sub" / "notes.txt").read_text() == "mine" and _complete(out, "old")


def test_file_at_out_and_file_as_parent_are_refused(tmp_path, capsys, monkeypatch):
    f = tmp_path / "paper.pdf"
    f.write_text("pdf")
    _no_flight(monkeypatch)
    for out in (f, f / "sub"):
        assert main(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(f) in err, err
    assert f.read_text() == "pdf" and sorted(p.name for p in tmp_path.iterdir()) == ["paper.pdf", "s.yaml"]


def test_nonempty_directory_without_manifest_and_symlink_refused(tmp_path):
    d = tmp_path / "data"
    d.mkdir()
    (d / "x.csv").write_text("1")
    with pytest.raises(OutputError, match="did not write"):
        StagedOutput(d)
    link = tmp_path / "link"
    link.symlink_to(d)
    with pytest.raises(OutputError, match="symbolic link"):
        StagedOutput(link)
    assert (d / "x.csv").read_text() == "1"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_unwritable_location_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="cannot"):
            StagedOutput(ro / "res")
    finally:
        ro.chmod(0o755)


def test_current_directory_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for out in (".", str(tmp_path), ".."):
        with pytest.raises(OutputError):
            StagedOutput(out)


def test_empty_directory_is_used(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    _result(out, "new")
    assert _complete(out, "new") and _siblings(out) == []


# -- replacing our own result ------------------------------------------------------------------

def test_replace_our_result_whole_and_leave_nothing_beside_it(tmp_path):
    out = tmp_path / "res"
    _result(out, "old")
    _result(out, "new")
    assert _complete(out, "new") and _siblings(out) == []


def test_replace_without_exchange_killed_between_the_renames_is_repaired(tmp_path, monkeypatch):
    """Where one atomic exchange is not available: old aside, new in. A kill after the first rename
    leaves the complete old result aside; the next run on the path puts it back first."""
    out = tmp_path / "res"
    _result(out, "old")
    monkeypatch.setattr(output, "_exchange", lambda a, b: False)
    real, calls = output._rename, []

    class Killed(BaseException):
        pass

    def rename(a, b):
        calls.append((a, b))
        if len(calls) == 2:
            raise Killed  # SIGKILL between the two renames: nothing after this runs
        real(a, b)
    monkeypatch.setattr(output, "_rename", rename)
    staged = StagedOutput(out)
    (staged.path / "a.txt").write_text("new")
    with pytest.raises(Killed):
        staged.commit()
    staging = staged.path
    output._PENDING.discard(staged)
    staged._release()  # the process is dead: its lock is gone, its staging directory stays
    assert not out.exists() and _complete(tmp_path / ".res.harness-old", "old") and staging.exists()
    monkeypatch.setattr(output, "_rename", real)
    StagedOutput(out).discard()  # the next run repairs before anything else
    assert _complete(out, "old") and _siblings(out) == []
    _result(out, "new")
    assert _complete(out, "new") and _siblings(out) == []


def test_replace_with_exchange_is_one_step(tmp_path, monkeypatch):
    """On Linux the swap is renameat2(RENAME_EXCHANGE): no rename-aside happens at all."""
    out = tmp_path / "res"
    _result(out, "old")
    monkeypatch.setattr(output, "_rename", lambda a, b: pytest.fail("rename used although exchange works"))
    a, b = tmp_path / "probe-a", tmp_path / "probe-b"
    a.mkdir()
    b.mkdir()
    if not output._exchange(a, b):
        pytest.skip("this system or filesystem has no RENAME_EXCHANGE")
    _result(out, "new")
    assert _complete(out, "new") and _siblings(out) == ["probe-a", "probe-b"]


@pytest.mark.slow
def test_reader_always_sees_a_complete_result(tmp_path):
    """A reader polling the path while it is replaced 30 times always finds a directory there, and
    never a mix of two versions or a partial new one (a reader that opened the old result just
    before a swap may see it removed afterwards, as after any replacement)."""
    import threading

    a, b = tmp_path / "probe-a", tmp_path / "probe-b"
    a.mkdir()
    b.mkdir()
    if not output._exchange(a, b):
        pytest.skip("this system or filesystem has no RENAME_EXCHANGE")
    out = tmp_path / "res"
    _result(out, "v0")
    seen, stop = [], threading.Event()

    def read():
        while not stop.is_set():
            try:
                fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
            except OSError as exc:
                seen.append(f"missing: {exc}")
                continue
            try:
                texts = []
                for name in ("a.txt", "sub/b.txt"):
                    f = os.open(name, os.O_RDONLY, dir_fd=fd)
                    texts.append(os.read(f, 100))
                    os.close(f)
                seen.append(texts[0] == texts[1] and texts[0].startswith(b"v") or f"torn {texts}")
            except FileNotFoundError:
                seen.append("old")  # opened the old result just before the swap; it is removed after
            finally:
                os.close(fd)
    t = threading.Thread(target=read)
    t.start()
    try:
        for i in range(1, 31):
            _result(out, f"v{i}")
    finally:
        stop.set()
        t.join()
    bad = [x for x in seen if x is not True and x != "old"]
    assert seen.count(True) > 30 and not bad, bad[:3]


def test_error_while_writing_keeps_the_old_result(tmp_path):
    out = tmp_path / "res"
    _result(out, "old")
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as tmp:
            (tmp / "a.txt").write_text("half")
            raise RuntimeError("crash")
    assert _complete(out, "old") and _siblings(out) == []


def test_stale_staging_removed_lookalike_kept(tmp_path):
    out = tmp_path / "res"
    stale = tmp_path / ".res.harness-new-dead1"
    stale.mkdir()
    (stale / output.STAGING_MARK).touch()
    (stale / "summary.json").write_text("{}")
    lookalike = tmp_path / ".res.harness-new-mine"
    lookalike.mkdir()
    (lookalike / "keep.txt").write_text("user")
    _result(out, "new")
    assert not stale.exists() and (lookalike / "keep.txt").read_text() == "user"


# -- concurrent runs --------------------------------------------------------------------------------

HOLDER = """
import sys, time
from pathlib import Path
from harness.report.output import StagedOutput
s = StagedOutput(sys.argv[1], command=["holder"])
(s.path / "a.txt").write_text("first")
Path(sys.argv[2]).write_text("staged")
while not Path(sys.argv[3]).exists():
    time.sleep(0.02)
s.commit()
"""


def test_concurrent_runs_one_result_one_clear_refusal(tmp_path, capsys, monkeypatch):
    out, ready, go = tmp_path / "res", tmp_path / "ready", tmp_path / "go"
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(out), str(ready), str(go)],
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        deadline = time.monotonic() + 60
        while not ready.exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        _no_flight(monkeypatch)
        assert main(["run", str(_scenario(tmp_path)), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "another harness process" in err, err
        go.write_text("")
        assert proc.wait(60) == 0
    finally:
        proc.kill()
    assert (out / "a.txt").read_text() == "first" and json.loads((out / MANIFEST).read_text())["files"] == ["a.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["go", "ready", "res", "s.yaml"]


# -- signals -------------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_mid_run_exits_cleanly_and_keeps_the_old_result(tmp_path, sig, code):
    from harness.loop.simulate import FAST_PATH_ENV

    out = tmp_path / "res"
    _result(out, "old")
    scenario = _scenario(tmp_path, duration_s=600.0)
    # the Python loop: seconds of flight, so the signal comes mid-flight (the compiled loop flies it in 0.1 s, and
    # the run could end before the signal)
    proc = subprocess.Popen([sys.executable, "-m", "harness", "run", str(scenario), "--out", str(out), "--no-plots"],
                            env={**os.environ, "PYTHONPATH": str(ROOT), FAST_PATH_ENV: "0"}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob(".res.harness-new-*")):  # the staging directory: it is flying
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        time.sleep(0.3)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == code
    lines = [ln for ln in err.splitlines() if ln.strip() and "it/s" not in ln and "step/s" not in ln]
    assert len(lines) == 1 and "interrupted by" in lines[0] and "Traceback" not in err, err
    assert _complete(out, "old") and _siblings(out) == ["s.yaml"]


def test_signal_during_startup_exits_cleanly(tmp_path):
    for delay in (0.15, 0.3, 0.6):  # the interpreter up, the heavy imports under way
        proc = subprocess.Popen([sys.executable, "-m", "harness", "trim"], env={**os.environ, "PYTHONPATH": str(ROOT)},
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
        if proc.returncode != -signal.SIGTERM:
            break  # -15: the signal came before Python reached the harness's first line (a loaded machine)
    if proc.returncode == 0:
        pytest.skip("the command finished before the signal")
    assert proc.returncode == 143 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.slow
def test_output_into_closed_pipe_no_traceback(tmp_path):
    """``harness trim | head -0``: the reader is gone before the first write."""
    proc = subprocess.Popen([sys.executable, "-m", "harness", "trim"], env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()
    err = proc.stderr.read()
    proc.wait(60)
    assert err == "" and proc.returncode == 141, err


# -- strict JSON -------------------------------------------------------------------------------------

def test_strict_json_has_no_nan_tokens_and_says_why():
    text = strict_json({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}, "e": 2})
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict token {c}"))
    assert doc["a"] is None and doc["b"] == [1.0, None] and doc["e"] == 2
    assert set(doc["non_finite"]["fields"]) == {"a", "b[1]", "c.d"} and doc["non_finite"]["reason"]


def test_run_writes_strict_json_with_provenance(tmp_path):
    out = tmp_path / "res"
    sc = _scenario(tmp_path, controllers=["ndi", "snac"], duration_s=0.5)
    assert main(["run", str(sc), "--out", str(out), "--no-plots"]) in (0, 1, 3)  # written whatever the verdict
    text = (out / "summary.json").read_text()
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict token {c}"))
    assert isinstance(doc["versions"].get("git_dirty", False), bool)
    crit = doc["provenance"]["controllers"]["snac"]["critic"]
    assert crit["file"].endswith(".json") and len(crit["weights_sha256"]) == 64 and crit["model_fingerprint"]
    assert doc["provenance"]["controllers"]["ndi"] == {}
    assert sorted(json.loads((out / MANIFEST).read_text())["files"]) == ["summary.json", "timeseries.csv"]


@pytest.mark.slow
def test_reproduce_defaults_under_runs_and_replaces_its_own_report(tmp_path, capsys, monkeypatch):
    cases = tmp_path / "cases"
    cases.mkdir()
    (cases / "a.yaml").write_text(yaml.safe_dump({**MINI, "name": "a", "duration_s": 0.3, "paper_jperf": {"ndi": 1.0}}))
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert main(["reproduce", "--scenarios", str(cases)]) == 0
    out = tmp_path / "runs" / "reproduction"
    files = json.loads((out / MANIFEST).read_text())["files"]
    assert {"report.md", "report.html", "cases/a/summary.json"} <= set(files)
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["reproduction"]
    (out / "cases" / "a" / "mine.txt").write_text("user")
    assert main(["reproduce", "--scenarios", str(cases)]) == 2
    assert "mine.txt" in capsys.readouterr().err and (out / "cases" / "a" / "mine.txt").exists()
