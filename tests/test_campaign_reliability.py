"""Campaigns that cannot mix, lose or lie (issue 19): a resume with changed inputs is refused, damaged sample
files are flown again, --workers is bounded, executors give the same rows, dask that is missing or does not
answer is one line, workers die with their campaign, an exported sample describes itself, and random bytes
or structures as a campaign file are refused in one line."""
from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aircraft_models.aircraft import DATA_DIR
from harness.campaign import runner as campaign
from harness.campaign.runner import load_campaign, run_campaign
from harness.cli.main import main

from .test_campaign import BASE, drop, flown, part_of, rows, write_campaign

ROOT = Path(__file__).parents[1]


def one_line_error(capsys) -> str:
    """The single stderr line of a refused command (asserting it is one line and no traceback)."""
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def last_line(capsys) -> str:
    """The closing line of a command that had drawn a progress bar (on stderr too) before it ended."""
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and not err.splitlines()[-1].startswith("mini_campaign"), err
    return err.splitlines()[-1]


# ---------------------------------------------------------------- 1. a resume never mixes inputs

@pytest.mark.slow
def test_resume_refused_when_the_users_aircraft_file_changed(tmp_path, monkeypatch, capsys):
    data = tmp_path / "data"
    data.mkdir()
    raw = yaml.safe_load((DATA_DIR / "cessna182.yaml").read_text())
    raw["name"] = "c182user"
    (data / "c182user.yaml").write_text(yaml.safe_dump(raw))
    monkeypatch.setenv("HARNESS_DATA_DIR", str(data))
    p = write_campaign(tmp_path, base={**BASE, "aircraft": "c182user", "controllers": ["ndi"]}, samples=3)
    out = tmp_path / "out"
    assert main(["campaign", str(p), "--out", str(out), "--workers", "0"]) == 0
    table = (out / "results.parquet").read_bytes()
    drop(out, (2,))  # as if killed before sample 2 finished
    raw["mass"]["weight_lbf"] *= 1.1
    (data / "c182user.yaml").write_text(yaml.safe_dump(raw))
    capsys.readouterr()
    assert main(["campaign", str(p), "--out", str(out), "--workers", "0"]) == 2
    err = one_line_error(capsys)
    assert "resume refused" in err and "the aircraft data c182user" in err, err
    assert flown(out) == [0, 1] and (out / "results.parquet").read_bytes() == table


def test_resume_refused_when_the_critic_changed(tmp_path, monkeypatch, capsys):
    cache = tmp_path / "cache"
    monkeypatch.setenv("HARNESS_CACHE_DIR", str(cache))
    p = write_campaign(tmp_path, base={**BASE, "controllers": ["snac_ndi"], "duration_s": 1.0}, samples=2)
    out = tmp_path / "out"
    run_campaign(p, out, workers=0, progress=False, report=False)
    drop(out, (1,))
    # a critic for the same aircraft and settings in the user cache, found before the shipped one
    from aircraft_models.aircraft import load_aircraft
    from controllers.snac import SHIPPED_DIR, SNACSettings, artifact_key

    shipped = SHIPPED_DIR / f"{artifact_key(load_aircraft('cessna182'), SNACSettings())}.json"
    (cache / "snac").mkdir(parents=True)
    (cache / "snac" / shipped.name).write_text(json.dumps(json.loads(shipped.read_text()), indent=3))
    shutil.copy(shipped.with_suffix(".npz"), cache / "snac" / shipped.with_suffix(".npz").name)
    with pytest.raises(campaign.CampaignError, match="resume refused.*the SNAC critic for cessna182"):
        run_campaign(p, out, workers=0, progress=False, report=False)
    assert flown(out) == [0]


def test_the_recorded_critic_of_each_aircraft_is_the_one_its_runs_load(tmp_path, monkeypatch):
    """campaign.json records, per aircraft, the critic its SNAC controllers load: the c172p's is keyed by its own
    critic weights (aircraft data), not by the default settings (which would record "none found")."""
    from controllers.snac import SHIPPED_DIR

    monkeypatch.setenv("HARNESS_CACHE_DIR", str(tmp_path / "cache"))
    c = load_campaign(write_campaign(tmp_path, base={**BASE, "controllers": ["snac_ndi"]}, samples=1))
    inputs = campaign.campaign_inputs(c, "analytic", {"cessna182", "c172p"})
    for name in ("cessna182", "c172p"):
        assert inputs[f"critic {name}"]["sha256"] != "none", inputs[f"critic {name}"]
        assert str(SHIPPED_DIR) in inputs[f"critic {name}"]["what"]


def test_resume_refused_when_the_code_changed_or_was_not_recorded(tmp_path, monkeypatch):
    p = write_campaign(tmp_path, base={**BASE, "controllers": ["ndi"]}, samples=2)
    out = tmp_path / "out"
    run_campaign(p, out, workers=0, progress=False, report=False)
    drop(out, (1,))
    run_campaign(p, out, workers=0, progress=False, report=False)  # nothing changed: resumes
    assert flown(out) == [0, 1]
    drop(out, (1,))
    monkeypatch.setattr(campaign, "code_version", lambda: "0" * 64)
    with pytest.raises(campaign.CampaignError, match="resume refused.*the harness code"):
        run_campaign(p, out, workers=0, progress=False, report=False)
    monkeypatch.undo()
    marker = out / campaign.MARKER
    doc = json.loads(marker.read_text())
    del doc["inputs"]  # a directory an earlier harness started
    marker.write_text(json.dumps(doc))
    with pytest.raises(campaign.CampaignError, match="did not record the inputs"):
        run_campaign(p, out, workers=0, progress=False, report=False)
    assert flown(out) == [0]


# ---------------------------------------------------------------- 2. a damaged sample file is flown again

def test_a_partial_or_foreign_sample_file_is_flown_again(tmp_path):
    p = write_campaign(tmp_path, samples=4)  # two controllers: two rows a sample
    out = tmp_path / "out"
    whole = run_campaign(p, out, workers=0, progress=False, report=False, batch=1)
    drop(out, (1,), keep_rows=1)  # one of its two rows
    part_of(out, 2).write_bytes(part_of(out, 2).read_bytes()[:-40])  # cut short (never by a crash: renamed whole)
    again = run_campaign(p, out, workers=0, progress=False, report=False)
    assert json.loads((out / "campaign.json").read_text())["timing"]["samples_flown_now"] == 2
    assert len(again) == 8 and len(pd.read_parquet(out / "results.parquet")) == 8
    pd.testing.assert_frame_equal(rows(again), rows(whole))


# ---------------------------------------------------------------- 3. progress and a truthful interruption

@pytest.mark.slow
def test_validating_many_samples_reports_progress(tmp_path, monkeypatch):
    bars: list[dict] = []

    class Bar:
        def __init__(self, total: int, desc: str) -> None:
            self.total, self.desc, self.n, self.unit = total, desc, 0, ""
            bars.append(self.__dict__)

        def update(self, n: int) -> None:
            self.n += n

        def close(self) -> None:
            self.__dict__["closed"] = True

        def __enter__(self):
            return self

        def __exit__(self, *exc) -> None:
            self.close()

    import harness.progress

    monkeypatch.setattr(harness.progress, "progress_bar", Bar)
    monkeypatch.setattr(campaign, "_QUIET_SAMPLES", 100)
    c = load_campaign(write_campaign(tmp_path, samples=2500, seed=12345))
    campaign.validate_samples(c, "analytic", progress=True)
    assert [b["desc"] for b in bars] == ["mini_campaign: drawing the samples", "mini_campaign: validating the samples"]
    assert all(b["closed"] and b["unit"] == "sample" and b["n"] == b["total"] == 2500 for b in bars)


def test_interrupted_before_any_sample_says_nothing_was_kept(tmp_path, monkeypatch, capsys):
    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(campaign, "validate_samples", interrupt)
    out = tmp_path / "out"
    assert main(["campaign", str(write_campaign(tmp_path)), "--out", str(out), "--workers", "0"]) == 130
    err = one_line_error(capsys)
    assert "nothing was written" in err and "parts/" not in err, err
    assert not out.exists()


def test_interrupted_while_flying_says_how_many_samples_are_kept_and_where(tmp_path, monkeypatch, capsys):
    real = campaign._write_part

    def interrupted_after_two(fd: int, batch: tuple, got: list) -> None:
        if 2 in batch:
            raise KeyboardInterrupt
        real(fd, batch, got)

    monkeypatch.setattr(campaign, "_write_part", interrupted_after_two)
    monkeypatch.setattr(campaign, "ANALYTIC_BATCH", 1)  # a part a sample
    out = tmp_path / "out"
    p = write_campaign(tmp_path, base={**BASE, "controllers": ["ndi"]}, samples=4)
    assert main(["campaign", str(p), "--out", str(out), "--workers", "0"]) == 130
    err = last_line(capsys)
    assert f"2 finished samples kept in {out / 'parts'}/" in err, err
    assert flown(out) == [0, 1]


def test_a_full_disk_while_writing_samples_is_one_line_and_keeps_the_written_ones(tmp_path, monkeypatch, capsys):
    real = campaign._write_part

    def full_after_one(fd: int, batch: tuple, got: list) -> None:
        if batch[0] >= 1:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd, batch, got)

    monkeypatch.setattr(campaign, "_write_part", full_after_one)
    monkeypatch.setattr(campaign, "ANALYTIC_BATCH", 1)
    out = tmp_path / "out"
    p = write_campaign(tmp_path, base={**BASE, "controllers": ["ndi"]}, samples=3)
    assert main(["campaign", str(p), "--out", str(out), "--workers", "0"]) == 2
    err = last_line(capsys)
    assert "cannot write sample 1: No space left on device" in err and "1 finished sample is kept" in err, err
    assert flown(out) == [0] and not (out / "results.parquet").exists()


# ---------------------------------------------------------------- 4. --workers is bounded

@pytest.mark.parametrize("workers", [10_000, 4 * (os.cpu_count() or 1) + 1])
def test_too_many_workers_are_refused_before_anything_starts(tmp_path, capsys, workers):
    out = tmp_path / "out"
    assert main(["campaign", str(write_campaign(tmp_path)), "--out", str(out), "--workers", str(workers)]) == 2
    err = one_line_error(capsys)
    assert f"--workers {workers}: more than 4 x the" in err, err
    assert not out.exists()


@pytest.mark.slow
def test_no_more_worker_processes_than_batches_to_fly(tmp_path, monkeypatch):
    started: list[int] = []
    real_pool, real_fly = campaign._new_pool, campaign._process_pool

    def pool(workers: int, *args, **kwargs):
        started.append(workers)
        return real_pool(workers, *args, **kwargs)

    def fly(c, batches, plant, workers, *args, **kwargs):
        started.append(workers)
        return real_fly(c, batches, plant, workers, *args, **kwargs)

    monkeypatch.setattr(campaign, "_new_pool", pool)
    monkeypatch.setattr(campaign, "_process_pool", fly)
    p = write_campaign(tmp_path, base={**BASE, "controllers": ["ndi"]}, samples=2)
    workers = min(8, 4 * (os.cpu_count() or 1))
    run_campaign(p, tmp_path / "out", workers=workers, batch=1, progress=False, report=False)
    assert started and max(started) == 2
    started.clear()
    run_campaign(p, tmp_path / "out", workers=workers, batch=1, progress=False, report=False)  # all done: none
    assert started == []


# ---------------------------------------------------------------- 5. executors are equal

@pytest.mark.slow
def test_a_critic_is_read_once_and_never_by_two_threads_at_once(monkeypatch):
    """The root cause of `SystemError: AST constructor recursion depth mismatch` under dask: a batch's
    threads all read the critic at once, and reading parses with ast, which is not thread-safe."""
    from aircraft_models.aircraft import load_aircraft
    from controllers import snac

    inside, most, calls = [0], [0], [0]
    guard = threading.Lock()

    def counting(real):
        def wrapper(*args, **kwargs):
            with guard:
                inside[0] += 1
                calls[0] += 1
                most[0] = max(most[0], inside[0])
            try:
                time.sleep(0.05)  # long enough for every thread to arrive while one is inside
                return real(*args, **kwargs)
            finally:
                with guard:
                    inside[0] -= 1
        return wrapper

    aircraft = load_aircraft("cessna182")
    monkeypatch.setattr(snac, "_CRITICS", {})
    monkeypatch.setattr(snac, "load_critic", counting(snac.load_critic))
    gate = threading.Barrier(6)
    got: list = []

    def read() -> None:
        gate.wait()
        got.append(snac.cached_critic(aircraft))

    threads = [threading.Thread(target=read) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert calls[0] == 1 and len(got) == 6 and all(c is got[0] for c in got)

    inside[0] = most[0] = calls[0] = 0
    monkeypatch.setattr(snac, "_code_text", counting(snac._code_text))
    monkeypatch.setenv("HARNESS_NO_DISK_CACHE", "1")  # computed, not read from the user cache
    snac.model_fingerprint.cache_clear()
    try:
        prints: list[str] = []
        threads = [threading.Thread(target=lambda: (gate.wait(), prints.append(snac.model_fingerprint())))
                   for _ in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        snac.model_fingerprint.cache_clear()
    assert most[0] == 1 and len(set(prints)) == 1 and len(prints) == 6


def test_two_batches_flown_at_once_each_step_only_their_own_runs(monkeypatch):
    """A dask worker with two threads flies two batches at once: each batch's runs step together, never
    with the other batch's (one global collector would take both)."""
    from harness.loop import fastloop

    flown_together: list[list[str]] = []
    monkeypatch.setattr(fastloop, "fly", lambda p: p)
    monkeypatch.setattr(fastloop, "fly_batch", lambda plans: (flown_together.append(list(plans)), plans)[1])
    gate = threading.Barrier(4)

    class Plan:  # what BatchCollector groups by: n, n_tel and the critic's shapes
        def __init__(self, name: str) -> None:
            self.name, self.n, self.n_tel = name, 1, 0
            self.args = [None] * fastloop._SHAPES + [type("S", (), {"shape": ()})()]

        def __repr__(self) -> str:
            return self.name

    order = ["a1", "b1", "a2", "b2"]

    def work(name: str) -> str:
        gate.wait()  # both batches have started before any of their runs is handed over
        time.sleep(0.05 * order.index(name))  # runs of the two batches arrive alternately
        return fastloop.fly_or_submit(Plan(name)).name

    results: dict[str, list] = {}
    batches = {"a": ["a1", "a2"], "b": ["b1", "b2"]}
    threads = [threading.Thread(target=lambda k=k: results.__setitem__(k, fastloop.batched(batches[k], work)))
               for k in batches]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == batches
    assert sorted(sorted(p.name for p in group) for group in flown_together) == [["a1", "a2"], ["b1", "b2"]]


@pytest.mark.slow
@pytest.mark.xdist_group("loopback_cluster")
def test_process_pool_local_scheduler_and_a_loopback_cluster_give_identical_snac_ndi_rows(tmp_path, loopback_cluster):
    base = {**BASE, "controllers": ["snac_ndi+abc"]}
    p = write_campaign(tmp_path, base=base, samples=6)
    pool = run_campaign(p, tmp_path / "pool", workers=1, progress=False, report=False)
    local = run_campaign(p, tmp_path / "local", scheduler="local", workers=1, progress=False, report=False)
    remote = run_campaign(p, tmp_path / "dask", scheduler=loopback_cluster.scheduler_address, progress=False,
                          report=False)
    assert (pool["status"] == "ok").all() and len(pool) == 6, pool["reason"].tolist()
    for other in (local, remote):
        pd.testing.assert_frame_equal(rows(other), rows(pool))


# ---------------------------------------------------------------- 6. a scheduler that does not answer

def loopback_server(reply: bytes | None):
    """A TCP server on 127.0.0.1 that accepts connections and sends ``reply`` (or nothing), never dask."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(16)
    held: list[socket.socket] = []

    def serve() -> None:
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            held.append(conn)
            if reply:
                try:
                    conn.sendall(reply)
                except OSError:
                    pass

    threading.Thread(target=serve, daemon=True).start()
    return srv, held


NOT_DASK = b"SSH-2.0-OpenSSH_9.6\r\n" + bytes(range(256)) * 4  # read by dask as an absurd frame length


@pytest.mark.slow
@pytest.mark.parametrize("reply", [None, NOT_DASK], ids=["silent", "not dask"])
def test_a_scheduler_that_does_not_answer_is_one_line_and_nothing_is_written(tmp_path, monkeypatch, capsys, reply):
    pytest.importorskip("distributed")
    monkeypatch.setattr(campaign, "CONNECT_TIMEOUT_S", 2.0)
    srv, held = loopback_server(reply)
    try:
        address = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
        out = tmp_path / "out"
        assert main(["campaign", str(write_campaign(tmp_path)), "--out", str(out), "--scheduler", address]) == 2
    finally:
        srv.close()
        for conn in held:
            conn.close()
    err = one_line_error(capsys)
    assert f"--scheduler {address}: no dask scheduler answered there within 2 s" in err, err
    assert not out.exists()


# ---------------------------------------------------------------- 7. workers die with their campaign

def _descendants(pid: int) -> set[int]:
    """The processes under ``pid``: its children, theirs, and so on (a forkserver's workers are its children)."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parents[int(stat.parent.name)] = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            pass  # a process that ended while we looked
    found, frontier = set(), {pid}
    while frontier:
        frontier = {k for k, up in parents.items() if up in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


#: ``harness campaign`` in a process that has a thread besides its main one (a notebook's kernel, a GUI): its
#: pool's workers come from a forkserver (harness.campaign.runner._start_method), children of the server
THREADED = ("import sys, threading, time; threading.Thread(target=time.sleep, args=(1e6,), daemon=True).start(); "
            "from harness.cli.main import main; sys.exit(main(sys.argv[1:]))")


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="reads the process tree from /proc (Linux)")
@pytest.mark.parametrize("parent", ["fork", "forkserver"])
def test_pool_workers_die_when_their_campaign_is_killed(tmp_path, parent):
    p = write_campaign(tmp_path, base={**BASE, "controllers": ["ndi"], "duration_s": 10.0}, samples=5000)
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    start = ["-m", "harness"] if parent == "fork" else ["-c", THREADED]
    proc = subprocess.Popen([sys.executable, *start, "campaign", str(p), "--out", str(tmp_path / "out"),
                             "--workers", "2"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        workers: set[int] = set()
        deadline = time.monotonic() + 120
        # the workers, and with a forkserver the server and multiprocessing's resource tracker
        while time.monotonic() < deadline and proc.poll() is None and len(workers) < (2 if parent == "fork" else 4):
            workers = _descendants(proc.pid)
            time.sleep(0.05)
        assert proc.poll() is None and len(workers) >= 2, "the campaign's workers never started"
        proc.send_signal(signal.SIGKILL)  # the campaign alone: its workers get no signal from us
        proc.wait()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.1)
        assert not [w for w in workers if _alive(w)], "a worker outlived its campaign"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left of this test's own process group
        except ProcessLookupError:
            pass


# ---------------------------------------------------------------- 8. dask not installed

def test_scheduler_without_dask_names_the_extra_and_writes_nothing(tmp_path, monkeypatch, capsys):
    for name in ("distributed", "dask.distributed"):
        monkeypatch.setitem(sys.modules, name, None)  # import of it fails as if not installed
    out = tmp_path / "out"
    assert main(["campaign", str(write_campaign(tmp_path)), "--out", str(out), "--scheduler", "local"]) == 2
    err = one_line_error(capsys)
    assert "[dask]" in err and "pip install 'snac-ndi-harness[dask]'" in err, err
    assert not out.exists()


def test_readme_names_the_dask_extra():
    row = next(line for line in (ROOT / "README.md").read_text().splitlines() if line.startswith("| `harness campaign"))
    assert "snac-ndi-harness[dask]" in row


# ---------------------------------------------------------------- 19. an exported sample describes itself

def test_an_exported_sample_describes_its_own_values_not_the_bases(tmp_path):
    base = {**BASE, "description": "the engine gives 80% of its thrust", "paper_jperf": {"ndi": 1.0e5}}
    p = write_campaign(tmp_path, base=base, samples=3)
    c = load_campaign(p)
    dest = tmp_path / "s2.yaml"
    assert main(["campaign", str(p), "--sample", "2", "--export", str(dest)]) == 0
    doc = yaml.safe_load(dest.read_text())
    factor = doc["failures"][0]["factor"]
    assert factor == c.values(2)["failures.0.factor"] != 0.8
    assert doc["description"].startswith(f"sample 2 of campaign mini_campaign ({p}): the base scenario mini")
    assert f"failures.0.factor = {factor:.6g}" in doc["description"]
    assert "80%" not in doc["description"] and "paper_jperf" not in doc


# ---------------------------------------------------------------- fuzzing the campaign reader

VALID = {"name": "fuzz", "scenario": "base.yaml", "samples": 3, "seed": 1,
         "dispersions": {"initial_offset.U_fps": {"uniform": [-5, 5]},
                         "failures.0.factor": {"normal": {"mean": 0.7, "sigma": 0.1, "low": 0.4, "high": 0.95}}},
         "grid": {"gains.ku": [0.2, 0.3]}}
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def refused_in_one_line(capsys, args: list[str]) -> int:
    code = main(args)
    err = capsys.readouterr().err.strip()
    assert code in (0, 2), (code, err)
    if code == 2:
        assert len(err.splitlines()) == 1 and "Traceback" not in err and err.startswith("harness: error: "), err
    return code


@FUZZ
@given(blob=st.one_of(st.binary(max_size=600),
                      st.builds(lambda b, cut, junk: b[:cut] + junk + b[cut:],
                                st.just(yaml.safe_dump(VALID).encode()), st.integers(0, 300), st.binary(max_size=12))))
def test_fuzz_bytes_as_a_campaign_file_are_refused_in_one_line(tmp_path_factory, capsys, blob):
    d = tmp_path_factory.mktemp("fuzz")
    (d / "c.yaml").write_bytes(blob)  # its base scenario does not exist: nothing can ever fly
    assert refused_in_one_line(capsys, ["campaign", str(d / "c.yaml"), "--out", str(d / "out")]) == 2
    assert not (d / "out").exists()


leaf = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                 st.text(max_size=12), st.sampled_from(["uniform", "normal", "follow", "choice", "constant",
                                                          "initial_offset.U_fps", "failures.0.factor", "../x"]))
tree = st.recursive(leaf, lambda kids: st.one_of(st.lists(kids, max_size=4),
                                                 st.dictionaries(st.one_of(st.text(max_size=10), st.integers()),
                                                                 kids, max_size=4)), max_leaves=12)


def mutated(doc: dict, path: list[str], value) -> dict:
    """``doc`` with the entry at ``path`` (as far as it exists) replaced by ``value``."""
    out = json.loads(json.dumps(doc))
    node = out
    for key in path[:-1]:
        if not isinstance(node.get(key), dict):
            break
        node = node[key]
    node[path[-1]] = value
    return out


PATHS = [["name"], ["scenario"], ["samples"], ["seed"], ["sampling"], ["controllers"], ["dispersions"], ["grid"],
         ["dispersions", "initial_offset.U_fps"], ["dispersions", "initial_offset.U_fps", "uniform"],
         ["dispersions", "failures.0.factor", "normal"], ["dispersions", "failures.0.factor", "normal", "sigma"],
         ["dispersions", "commands.0.size"], ["grid", "gains.ku"], ["grid", "failures.0.after_s"], ["extra"]]


@pytest.mark.slow
@FUZZ
@given(path=st.sampled_from(PATHS), value=tree)
def test_fuzz_mutated_campaign_structures_are_refused_in_one_line_or_export(tmp_path_factory, capsys, path, value):
    d = tmp_path_factory.mktemp("fuzz")
    (d / "base.yaml").write_text(yaml.safe_dump(BASE))
    doc = mutated(VALID, path, value)
    if isinstance(doc.get("samples"), int) and doc["samples"] > 50:
        doc["samples"] = 50  # the export draws every sample: keep each example quick
    (d / "c.yaml").write_text(yaml.safe_dump(doc, allow_unicode=True, sort_keys=False))
    refused_in_one_line(capsys, ["campaign", str(d / "c.yaml"), "--sample", "0", "--export", str(d / "s0.yaml")])
