"""Campaigns: sampling (distributions, seeds, Latin hypercube, grid), schema errors, resume after a
kill, a failing sample, executors giving identical rows, and --sample K --export re-flying row K."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats

from aircraft_models.failures import FAILURE_KINDS
from harness.campaign.report import wilson
from harness.campaign.runner import CampaignError, load_campaign, run_campaign, validate_samples
from harness.cli.main import main

ROOT = Path(__file__).parents[1]
BASE = {
    "name": "mini", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
    "duration_s": 2.0, "dt_s": 0.01, "controllers": ["ndi", "ndi+abc"],
    "commands": [{"channel": "U", "time_s": 0.5, "size": 5.0}],
    "failures": [{"kind": "thrust_scale", "factor": 0.8, "after_s": 1.0}],
}
#: columns that legitimately differ between two flights of the same sample
TIMING = ["wall_s"]


def write_campaign(tmp_path: Path, base: dict | None = None, name: str = "c.yaml", **fields) -> Path:
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base or BASE))
    doc = {"name": "mini_campaign", "scenario": "base.yaml", "samples": 4, "seed": 7,
           "dispersions": {"initial_offset.U_fps": {"uniform": [-5, 5]},
                           "failures.0.factor": {"uniform": [0.5, 0.9]}}}
    doc.update(fields)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def rows(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=TIMING).reset_index(drop=True)


def flown(out: Path) -> list[int]:
    """The samples with rows in the campaign directory's part files."""
    import pyarrow.parquet as pq

    return sorted({k for p in (out / "parts").glob("*.parquet")
                   for k in pq.read_table(p, columns=["sample"]).column("sample").to_pylist()})


def drop(out: Path, samples, keep_rows: int = 0) -> None:
    """As if the campaign had been killed before ``samples`` finished: their rows taken out of the part files
    (``keep_rows`` of each kept: a sample left incomplete)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    for p in (out / "parts").glob("*.parquet"):
        t = pq.read_table(p)
        ks = t.column("sample").to_pylist()
        seen: dict[int, int] = {}
        keep = []
        for k in ks:
            seen[k] = seen.get(k, 0) + 1
            keep.append(k not in samples or seen[k] <= keep_rows)
        if not all(keep):
            t = t.filter(pa.array(keep))
            if len(t):
                pq.write_table(t, p)
            else:
                p.unlink()


def part_of(out: Path, k: int) -> Path:
    """The part file that holds sample ``k``."""
    import pyarrow.parquet as pq

    return next(p for p in (out / "parts").glob("*.parquet")
                if k in pq.read_table(p, columns=["sample"]).column("sample").to_pylist())


# ---------------------------------------------------------------- sampling

def test_each_distribution_has_its_moments_and_range(tmp_path):
    n = 4000
    c = load_campaign(write_campaign(tmp_path, samples=n, dispersions={
        "initial_offset.U_fps": {"uniform": [-4, 6]},
        "initial_offset.W_fps": {"normal": {"mean": 1.0, "sigma": 2.0}},
        "initial_offset.Q_dps": {"normal": {"mean": 0.0, "sigma": 1.0, "low": -0.5, "high": 2.0}},
        "gains.ku": {"lognormal": {"mu": -1.5, "sigma": 0.3}},
        "ndi.inverse": {"choice": ["exact", "approximate"]},
        "adaptation.sigma": {"constant": 2.0e-4},
    }))
    v = pd.DataFrame([c.values(k) for k in range(n)])
    u = v["initial_offset.U_fps"]
    assert u.min() >= -4 and u.max() <= 6
    assert abs(u.mean() - 1.0) < 4 * 10 / math.sqrt(12 * n)
    w = v["initial_offset.W_fps"]
    assert abs(w.mean() - 1.0) < 4 * 2 / math.sqrt(n) and abs(w.std() - 2.0) < 0.1
    q = v["initial_offset.Q_dps"]
    tn = stats.truncnorm(-0.5, 2.0)
    assert q.min() >= -0.5 and q.max() <= 2.0
    assert abs(q.mean() - tn.mean()) < 4 * tn.std() / math.sqrt(n)
    ku = np.log(v["gains.ku"])
    assert abs(ku.mean() + 1.5) < 4 * 0.3 / math.sqrt(n) and abs(ku.std() - 0.3) < 0.02
    assert set(v["ndi.inverse"]) == {"exact", "approximate"}
    assert abs((v["ndi.inverse"] == "exact").mean() - 0.5) < 4 * 0.5 / math.sqrt(n)
    assert (v["adaptation.sigma"] == 2.0e-4).all()


def test_latin_hypercube_puts_one_draw_in_each_stratum(tmp_path):
    n = 50
    disp = {"initial_offset.U_fps": {"uniform": [-5, 5]},
            "initial_offset.W_fps": {"normal": {"mean": 0.0, "sigma": 1.0}}}

    def strata(sampling):
        c = load_campaign(write_campaign(tmp_path, samples=n, sampling=sampling, dispersions=disp))
        v = pd.DataFrame([c.values(k) for k in range(n)])
        su = np.floor((v["initial_offset.U_fps"] + 5) / 10 * n).astype(int)
        sw = np.floor(stats.norm.cdf(v["initial_offset.W_fps"]) * n).astype(int)
        return sorted(su), sorted(sw)

    su, sw = strata("latin_hypercube")
    assert su == list(range(n)) and sw == list(range(n))
    su, sw = strata("random")  # 50 independent draws all in distinct strata: probability 50!/50^50
    assert su != list(range(n))


def test_seeds_and_values_depend_only_on_the_campaign_seed_and_the_index(tmp_path):
    c = load_campaign(write_campaign(tmp_path, samples=20))
    for k in (0, 5, 19):
        assert c.sample_seed(k) == int(np.random.SeedSequence([7, k]).generate_state(1)[0])
        assert c.scenario(k).seed == c.sample_seed(k)
    assert len({c.sample_seed(k) for k in range(20)}) == 20
    forward = [c.values(k) for k in range(20)]
    again = load_campaign(write_campaign(tmp_path, name="again.yaml", samples=20))
    assert [again.values(k) for k in reversed(range(20))] == forward[::-1]
    other = load_campaign(write_campaign(tmp_path, name="other.yaml", samples=20, seed=8))
    assert other.values(0) != forward[0]


def test_grid_is_crossed_with_the_draws_and_follow_mirrors_a_value(tmp_path):
    c = load_campaign(write_campaign(
        tmp_path, samples=3,
        dispersions={"commands.0.size": {"uniform": [2, 8]},
                     "initial_offset.U_fps": {"follow": {"path": "commands.0.size", "scale": -1, "offset": 1}}},
        grid={"trim.airspeed_fps": [160.0, 175.0], "gains.ku": [0.2, 0.3]}))
    assert c.n_samples == 12
    v = [c.values(k) for k in range(12)]
    cells = [(x["trim.airspeed_fps"], x["gains.ku"]) for x in v]
    assert cells == [(a, b) for a in (160.0, 175.0) for b in (0.2, 0.3) for _ in range(3)]
    for k in range(12):  # every grid cell sees the same three draws
        assert v[k]["commands.0.size"] == v[k % 3]["commands.0.size"]
        assert v[k]["initial_offset.U_fps"] == pytest.approx(1 - v[k]["commands.0.size"])
    sc = c.scenario(4)
    assert sc.trim.airspeed_fps == 160.0 and sc.gains.ku == 0.3 and sc.commands[0].size == v[4]["commands.0.size"]


# ---------------------------------------------------------------- schema errors

BAD = {
    "unknown key": ({"colour": "red"}, "colour: unknown key"),
    "missing samples": ({"samples": None}, "samples: Field required"),
    "zero samples": ({"samples": 0}, "samples:"),
    "empty uniform": ({"dispersions": {"initial_offset.U_fps": {"uniform": [3, 3]}}}, "low < high"),
    "two distributions": ({"dispersions": {"initial_offset.U_fps": {"uniform": [0, 1], "constant": 2}}},
                          "exactly one of"),
    "unknown distribution": ({"dispersions": {"initial_offset.U_fps": {"gamma": [1, 2]}}},
                             "dispersions.initial_offset.U_fps.gamma: unknown key"),
    "negative sigma": ({"dispersions": {"initial_offset.U_fps": {"normal": {"mean": 0, "sigma": -1}}}},
                       "sigma"),
    "dispersing the seed": ({"dispersions": {"seed": {"constant": 3}}}, "seed is set by the campaign"),
    "unknown sampling": ({"sampling": "sobol"}, "sampling:"),
    "follow of nothing": ({"dispersions": {"commands.0.size": {"follow": {"path": "gains.kq"}}}}, "follow.path"),
    "no such list entry": ({"dispersions": {"failures.3.factor": {"uniform": [0, 1]}}},
                           "failures.3.factor: the base scenario's failures has 1 entries, no entry 3"),
    "invalid sample": ({"dispersions": {"failures.0.factor": {"uniform": [-2, -1]}}},
                       "sample 0 (failures.0.factor = -1."),
    "unknown scenario field": ({"dispersions": {"initial_offset.X_fps": {"constant": 1}}},
                               "initial_offset.X_fps: unknown key"),
    "missing base": ({"scenario": "nowhere.yaml"}, "nowhere.yaml: cannot read"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_bad_campaign_is_refused_in_one_line_before_anything_runs(tmp_path, capsys, case):
    fields, expected = BAD[case]
    p = write_campaign(tmp_path, **{k: v for k, v in fields.items() if v is not None})
    if fields.get("samples", 1) is None:
        raw = yaml.safe_load(p.read_text())
        del raw["samples"]
        p.write_text(yaml.safe_dump(raw))
    out = tmp_path / "out"
    assert main(["campaign", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert expected in err, err
    assert not out.exists()


def test_invalid_sample_names_the_path_and_value(tmp_path):
    p = write_campaign(tmp_path, samples=6, dispersions={"initial_offset.U_fps": {"uniform": [-1, 1]},
                                                          "failures.0.after_s": {"uniform": [1, 3]}})
    with pytest.raises(CampaignError, match=r"sample \d \(failures.0.after_s = 2\.\d+\) is not a valid scenario: "
                                            r"failures.0.after_s 2\.\d+ is after the end of the run"):
        validate_samples(load_campaign(p))


def test_an_invalid_sample_found_while_flying_stops_the_campaign_keeping_the_batches_before(tmp_path):
    """Only a few samples are validated up front (runner.probe_samples): one invalid by a combination of values
    is found where it flies, and refused naming it, as validate_samples would; the batches before stay."""
    from harness.campaign.runner import probe_samples

    p = write_campaign(tmp_path, samples=40, dispersions={"failures.0.after_s": {"uniform": [0.5, 1.5]},
                                                          "duration_s": {"uniform": [1.0, 3.0]}})
    c = load_campaign(p)
    probed = set(probe_samples(c, 4))
    invalid = [k for k in range(c.n_samples) if c.values(k)["failures.0.after_s"] >= c.values(k)["duration_s"]]
    assert invalid and not probed & set(invalid), "the seed must give an invalid sample the probe does not see"
    out = tmp_path / "out"
    with pytest.raises(CampaignError, match=rf"sample {invalid[0]} \(.*\) is not a valid scenario: .*finished "
                                            r"samples? (is|are) kept in"):
        run_campaign(p, out, workers=0, batch=4, progress=False, report=False)
    assert flown(out) == list(range(invalid[0] // 4 * 4)) and not (out / "results.parquet").exists()


def test_output_dir_not_ours_is_refused_and_left_alone(tmp_path, capsys):
    p = write_campaign(tmp_path)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["campaign", str(p), "--out", str(out)]) == 2
    assert "not written by `harness campaign`" in capsys.readouterr().err
    assert [f.name for f in out.iterdir()] == ["notes.txt"] and (out / "notes.txt").read_text() == "keep me"


# ---------------------------------------------------------------- flying

@pytest.mark.slow
def test_campaign_writes_one_row_per_sample_and_controller_and_a_report(tmp_path):
    p = write_campaign(tmp_path, samples=3)
    df = run_campaign(p, tmp_path / "out", workers=0, progress=False)
    out = tmp_path / "out"
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 6 and sorted(zip(table["sample"], table["controller"])) == \
        [(k, c) for k in range(3) for c in ("ndi", "ndi+abc")]
    pd.testing.assert_frame_equal(rows(table), rows(df))
    for col in ("seed", "initial_offset.U_fps", "failures.0.factor", "status", "verdict", "jperf", "j_normalised",
                "wall_s"):
        assert col in table
    assert (table["status"] == "ok").all() and (table["jperf"] > 0).all()
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["rows"] == 6 and meta["versions"]["numpy"] == np.__version__ and len(meta["file_sha256"]) == 64
    assert meta["campaign_text"] == p.read_text()
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 3 and 'src="http' not in page
    md = (out / "report.md").read_text()
    for ctrl, g in table.groupby("controller"):  # a run passes on its verdict, or on status ok where none is given
        n_pass = int((g["verdict"] == "pass").sum() if (g["verdict"] != "").all() else (g["status"] == "ok").sum())
        assert f"| {ctrl} | {n_pass} | 3 | {n_pass / 3:.3f} |" in md
    assert "--sample 0 --export" in md


@pytest.mark.slow
def test_resume_flies_only_the_missing_samples_and_gives_the_uninterrupted_rows(tmp_path):
    p = write_campaign(tmp_path, samples=6)
    whole = run_campaign(p, tmp_path / "whole", workers=0, progress=False, report=False)
    part = tmp_path / "part"
    run_campaign(p, part, workers=0, progress=False, report=False, batch=1)
    drop(part, (1, 4, 5))  # as if killed before these finished; one part damaged
    part_of(part, 3).write_bytes(b"PAR1\x15\x04")
    resumed = run_campaign(p, part, workers=0, progress=False, report=False)
    timing = json.loads((part / "campaign.json").read_text())["timing"]
    assert timing["samples_flown_now"] == 4 and timing["samples_already_done"] == 2
    assert len(resumed) == 12
    pd.testing.assert_frame_equal(rows(resumed), rows(whole))
    other = write_campaign(tmp_path, name="other.yaml", samples=7)
    with pytest.raises(CampaignError, match="other settings"):
        run_campaign(other, part, workers=0, progress=False)


@pytest.mark.slow
def test_a_sample_that_cannot_fly_is_recorded_failed_and_the_campaign_goes_on(tmp_path):
    p = write_campaign(tmp_path, samples=2, grid={"trim.airspeed_fps": [168.9, 30.0]})
    df = run_campaign(p, tmp_path / "out", workers=0, progress=False)
    bad = df[df["trim.airspeed_fps"] == 30.0]
    good = df[df["trim.airspeed_fps"] == 168.9]
    assert len(bad) == 4 and (bad["status"] == "failed").all() and (bad["verdict"] == "fail").all()
    assert bad["reason"].str.contains("TrimError: trim of cessna182 at 30 ft/s").all()
    assert len(good) == 4 and (good["status"] == "ok").all()
    assert "failed to fly" in (tmp_path / "out" / "report.md").read_text()


@pytest.mark.slow
def test_process_pool_flying_batches_gives_the_rows_of_the_in_process_run(tmp_path):
    p = write_campaign(tmp_path, samples=3)
    inproc = run_campaign(p, tmp_path / "a", workers=0, progress=False, report=False)
    pooled = run_campaign(p, tmp_path / "b", workers=2, batch=2, progress=False, report=False)  # batches (0, 1), (2,)
    pd.testing.assert_frame_equal(rows(pooled), rows(inproc))
    assert flown(tmp_path / "b") == [0, 1, 2] and len(list((tmp_path / "b" / "parts").glob("*.parquet"))) == 2


@pytest.mark.slow
def test_exported_sample_flies_to_its_row_through_harness_run(tmp_path, capsys):
    p = write_campaign(tmp_path, samples=3)
    df = run_campaign(p, tmp_path / "out", workers=0, progress=False, report=False)
    dest = tmp_path / "s2.yaml"
    assert main(["campaign", str(p), "--sample", "2", "--export", str(dest)]) == 0
    assert main(["campaign", str(p), "--sample", "2", "--export", str(dest)]) == 2  # never overwritten
    assert "not overwritten" in capsys.readouterr().err
    # 1: a verdict fails; 3: undetermined (this 2 s base scenario leaves no final window)
    assert main(["run", str(dest), "--out", str(tmp_path / "run"), "--no-plots"]) in (0, 1, 3)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    row = df[df["sample"] == 2].set_index("controller")
    assert set(summary["controllers"]) == set(row.index)
    for ctrl, res in summary["controllers"].items():
        assert res["jperf"] == pytest.approx(row.loc[ctrl, "jperf"], rel=1e-9)
        assert res["status"] == row.loc[ctrl, "status"] == "ok"
        assert res.get("verdict", "") == row.loc[ctrl, "verdict"]
        assert res["verdict_reason"] == row.loc[ctrl, "verdict_reason"]
    assert summary["scenario_definition"]["seed"] == row["seed"].iloc[0]
    assert main(["campaign", str(p), "--sample", "3", "--export", str(tmp_path / "s3.yaml")]) == 2
    assert "sample 3 does not exist" in capsys.readouterr().err


def test_wilson_interval():
    lo, hi = wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    assert wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)


def test_shipped_campaigns_validate_on_both_plants():
    files = sorted((ROOT / "campaigns").glob("*.yaml"))
    names = {f.stem for f in files}
    assert {"nominal", "nominal_calm", "thrust_scale", "elevator_scale", "cm_alpha_estimate"} <= names
    for f in files:
        if f.stem.endswith("_base"):
            continue
        c = load_campaign(f)
        kinds = {fl.get("kind") for fl in c.base.get("failures") or []}
        # nominal campaigns fly no failure; a failure campaign flies known kinds, the one it is named after
        # among them when it is named after one (cg_shift: a Cm_alpha change with an elevator offset)
        assert not kinds if f.stem.startswith("nominal") else kinds and kinds <= set(FAILURE_KINDS)
        assert f.stem not in FAILURE_KINDS or f.stem in kinds
        for plant in ("analytic", "jsbsim"):
            for k in (0, c.n_samples - 1):
                c.scenario(k, plant)


# ---------------------------------------------------------------- slow: executors, worker death, a real kill

def die_on_sample_one(c, indices, plant):
    """A flyer whose worker process dies (SIGKILL) on sample 1."""
    from harness.campaign.runner import fly_samples

    if 1 in indices:
        os.kill(os.getpid(), signal.SIGKILL)
    return fly_samples(c, indices, plant)


@pytest.mark.slow
def test_a_worker_that_dies_is_recorded_failed_and_the_campaign_goes_on(tmp_path):
    p = write_campaign(tmp_path, samples=4)
    df = run_campaign(p, tmp_path / "out", workers=2, progress=False, report=False, flyer=die_on_sample_one)
    assert len(df) == 8
    dead = df[df["sample"] == 1]
    assert (dead["status"] == "failed").all() and dead["reason"].str.contains("worker process died").all()
    assert (df[df["sample"] != 1]["status"] == "ok").all()


@pytest.mark.slow
@pytest.mark.xdist_group("loopback_cluster")
def test_workers_1_2_and_dask_give_identical_rows(tmp_path, loopback_cluster):
    p = write_campaign(tmp_path, samples=4)
    one = run_campaign(p, tmp_path / "w1", workers=1, progress=False, report=False)
    two = run_campaign(p, tmp_path / "w2", workers=2, progress=False, report=False)
    assert loopback_cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    remote = run_campaign(p, tmp_path / "dask", scheduler=loopback_cluster.scheduler_address, progress=False,
                          report=False)
    local = run_campaign(p, tmp_path / "local", scheduler="local", workers=1, progress=False, report=False)
    assert json.loads((tmp_path / "dask" / "campaign.json").read_text())["executor"]["kind"] == "dask.distributed"
    for other in (two, remote, local):
        pd.testing.assert_frame_equal(rows(other), rows(one))


@pytest.mark.slow
def test_200_samples_killed_half_way_and_resumed_equal_an_uninterrupted_run(tmp_path):
    # 20 s flights: the second half takes a second or more, far longer than the poll below and the kill (with 1 s
    # flights the compiled core flew the rest of the campaign before it, one run in three)
    base = {**BASE, "duration_s": 20.0, "controllers": ["ndi"]}
    p = write_campaign(tmp_path, base=base, samples=200)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "harness", "campaign", str(p), "--out", str(out), "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if len(flown(out)) >= 100 if (out / "parts").exists() else False:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the campaign ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n_done = len(flown(out))
    assert 100 <= n_done < 200 and not (out / "results.parquet").exists()
    resumed = run_campaign(p, out, workers=2, progress=False, report=False)
    whole = run_campaign(p, tmp_path / "whole", workers=0, progress=False, report=False)
    assert len(resumed) == 200 and resumed["sample"].tolist() == list(range(200))
    assert json.loads((out / "campaign.json").read_text())["timing"]["samples_flown_now"] == 200 - n_done
    pd.testing.assert_frame_equal(rows(resumed), rows(whole))


@pytest.mark.slow
@pytest.mark.jsbsim
def test_jsbsim_campaign_sample_re_flies_to_its_row(tmp_path):
    p = write_campaign(tmp_path, samples=2)
    df = run_campaign(p, tmp_path / "out", plant="jsbsim", workers=0, progress=False, report=False)
    assert (df["plant"] == "jsbsim").all() and (df["status"] == "ok").all()
    dest = tmp_path / "s1.yaml"
    assert main(["campaign", str(p), "--plant", "jsbsim", "--sample", "1", "--export", str(dest)]) == 0
    assert yaml.safe_load(dest.read_text())["plant"] == "jsbsim"
    assert main(["run", str(dest), "--out", str(tmp_path / "run"), "--no-plots"]) in (0, 1, 3)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    row = df[df["sample"] == 1].set_index("controller")
    for ctrl, res in summary["controllers"].items():
        assert res["jperf"] == pytest.approx(row.loc[ctrl, "jperf"], rel=1e-9)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_dask_scheduler_and_worker_started_by_hand_give_the_rows_of_the_process_pool(tmp_path):
    """`dask scheduler` and `dask worker` as a cluster's admin starts them (on loopback): a task a batch."""
    from dask.distributed import Client

    p = write_campaign(tmp_path, samples=5)
    pool = run_campaign(p, tmp_path / "pool", workers=2, batch=2, progress=False, report=False)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    quiet = {"env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], **quiet)]
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nworkers", "2",
                                       "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"], **quiet))
        deadline = time.monotonic() + 120
        while True:  # the scheduler up, then both workers connected
            try:
                with Client(address, timeout=5) as client:
                    client.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
                break
            except OSError:
                assert time.monotonic() < deadline, "the dask cluster did not start"
                time.sleep(0.5)
        remote = run_campaign(p, tmp_path / "dask", scheduler=address, batch=2, progress=False, report=False)
    finally:
        for proc in reversed(procs):
            os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs:
            proc.wait(timeout=30)
    meta = json.loads((tmp_path / "dask" / "campaign.json").read_text())
    assert meta["executor"] == {"kind": "dask.distributed", "scheduler": address, "address": address}
    assert meta["batch"] == 2 and len(list((tmp_path / "dask" / "parts").glob("*.parquet"))) == 3  # (0,1) (2,3) (4,)
    pd.testing.assert_frame_equal(rows(remote), rows(pool))
