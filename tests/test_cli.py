"""``harness run`` and ``harness trim``: outputs, and one-line refusals of bad input."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

from harness.cli.main import main

SCENARIOS = Path(__file__).parents[1] / "scenarios"
GOOD = {
    "name": "mini", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
    "duration_s": 3.0, "dt_s": 0.01, "controllers": ["ndi"], "initial_offset": {"U_fps": 5.0},
}


def _write(tmp_path, content) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
    return p


def _bad(**changes):
    d = {**GOOD, **changes}
    return {k: v for k, v in d.items() if v is not None}


BAD = {
    "unknown key": (_bad(colour="red"), "colour: unknown key"),
    "missing key": (_bad(duration_s=None), "duration_s: Field required"),
    "wrong type": (_bad(dt_s="fast"), "dt_s:"),
    "negative duration": (_bad(duration_s=-1), "duration_s:"),
    "negative time step": (_bad(dt_s=-0.01), "dt_s:"),
    "unknown controller": (_bad(controllers=["pid"]), "unknown controller 'pid'"),
    "unknown aircraft": (_bad(aircraft="b747"), "unknown aircraft 'b747'"),
    "unknown failure kind": (_bad(failures=[{"kind": "wing_off", "factor": 1, "after_s": 1}]), "failures.0.kind"),
    "failure after the end": (_bad(failures=[{"kind": "thrust_scale", "factor": 0.5, "after_s": 9}]), "after_s"),
    "nested unknown key": (_bad(trim={"airspeed_fps": 168.9, "altitude_ft": 1000, "mach": 0.2}), "trim.mach"),
    "unknown criterion metric": (_bad(criteria={"settle_time_s": {"max": 5}}),
                                 "criteria: unknown metric 'settle_time_s'"),
    "not YAML": ("name: [unclosed\n  - x: : :", "not valid YAML"),
    "not a mapping": ("- just\n- a list\n", "expected a mapping"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_exits_2_with_one_line(tmp_path, capsys, case):
    content, expected = BAD[case]
    path = _write(tmp_path, content)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and expected in err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["s.yaml"]


def test_missing_file_and_untrimmable_condition(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.yaml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    path = _write(tmp_path, _bad(trim={"airspeed_fps": 330.0, "altitude_ft": 1000}))
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "needs thrust" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_console_script_prints_no_traceback(tmp_path):
    path = _write(tmp_path, _bad(controllers=["pid"]))
    proc = subprocess.run([sys.executable, "-m", "harness", "run", str(path)], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_the_command_line_leaves_with_its_code_its_output_and_its_exit_handlers_done(tmp_path):
    """``python -m harness`` leaves without the interpreter's teardown (``harness.__main__.leave``): the exit
    code, every line printed to a pipe, the files, and the exit handlers' work (the JSBSim plants' shared
    aircraft copy in the temporary folder removed) are what a plain exit gives."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    path = _write(tmp_path, {**GOOD, "plant": "jsbsim", "aircraft": "c172p", "duration_s": 1.0})
    proc = subprocess.run([sys.executable, "-m", "harness", "run", str(path), "--out", str(tmp_path / "out"),
                           "--no-plots"], capture_output=True, text=True, cwd=tmp_path,
                          env={**os.environ, "TMPDIR": str(tmp)})
    assert proc.returncode == 3, proc.stderr  # undetermined: 1 s leaves no final window, as it warns
    assert proc.stderr.startswith("warning: ") and "no final window" in proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[0].startswith("mini: jsbsim plant") and lines[-1] == f"results: {tmp_path / 'out'}/"
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["controllers"]["ndi"]["verdict"] == "undetermined"
    assert [p.name for p in tmp.iterdir() if p.name.startswith("jsbsim-")] == []  # the run's aircraft copy


def test_leaving_waits_for_a_running_thread_as_a_plain_exit_does():
    """With a thread still running that is not a daemon, ``leave`` is ``sys.exit`` (which waits for it)."""
    import threading

    from harness.__main__ import leave

    release = threading.Event()
    worker = threading.Thread(target=release.wait)
    worker.start()
    try:
        with pytest.raises(SystemExit) as exc:
            leave(3)
        assert exc.value.code == 3
    finally:
        release.set()
        worker.join()


@pytest.mark.slow
def test_run_writes_summary_timeseries_and_plots(tmp_path, capsys):
    """A settled pitch step: both runs ok and passing, so exit 0; summary.json carries each run's verdict,
    metrics and evaluated criteria."""
    path = _write(tmp_path, {**GOOD, "duration_s": 20.0, "controllers": ["ndi", "ndi+abc"], "commands": [
        {"channel": "theta", "time_s": 1.0, "size": -1.0}]})
    out = tmp_path / "res"
    assert main(["run", str(path), "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "ndi+abc" in table and "Jperf" in table and "verdict" in table
    summary = json.loads((out / "summary.json").read_text())
    for name in ("ndi", "ndi+abc"):
        s = summary["controllers"][name]
        assert s["status"] == "ok" and s["verdict"] == "pass" and s["failing_criteria"] == []
        assert s["jperf"] > 0 and s["metrics"]["jperf"] == s["jperf"]
        assert 0 < s["metrics"]["settling_time_theta_s"] < 19.0
        assert s["criteria"]["limit_cycle_theta_pp_deg"] == {
            "value": s["metrics"]["limit_cycle_theta_pp_deg"], "limit": {"max": 0.1}, "passed": True,
            "margin": pytest.approx(0.1 - s["metrics"]["limit_cycle_theta_pp_deg"]), "source": "default",
            "reason": s["criteria"]["limit_cycle_theta_pp_deg"]["reason"]}
    assert summary["versions"]["numpy"] and summary["scenario_definition"]["name"] == "mini"
    ts = pd.read_csv(out / "timeseries.csv")
    assert {"t_s", "U_fps", "W_fps", "Q_dps", "theta_deg", "elevator_deg", "thrust_lbf", "U_ref_fps",
            "theta_ref_deg", "ku", "kq", "ktheta", "abc_w_pitch"} <= set(ts.columns)
    assert set(ts.controller) == {"ndi", "ndi+abc"} and len(ts) == 2 * 2001
    assert ts[ts.t_s > 1.0].theta_ref_deg.iloc[0] == pytest.approx(ts.theta_ref_deg.iloc[0] - 1.0)
    for png in ("response.png", "telemetry.png"):
        assert (out / png).stat().st_size > 10_000


def test_failing_verdict_exits_1_and_names_the_criterion(tmp_path, capsys):
    """Fig. 7's marginal gains: NDI flies to the end (status ok) in a limit cycle; the run fails its verdict on
    the pitch oscillation criterion, the table names it, and harness run exits 1."""
    path = _write(tmp_path, {**GOOD, "duration_s": 25.0, "gains": {"ku": 0.13, "kq": 5.0, "ktheta": 8.0},
                             "initial_offset": {}, "commands": [{"channel": "theta", "time_s": 1.0, "size": -1.49}]})
    out = tmp_path / "res"
    assert main(["run", str(path), "--out", str(out), "--no-plots"]) == 1
    table = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())["controllers"]["ndi"]
    assert s["status"] == "ok" and s["verdict"] == "fail"
    assert s["failing_criteria"][0] == "limit_cycle_theta_pp_deg"
    assert s["criteria"]["limit_cycle_theta_pp_deg"]["margin"] < 0
    row = next(line for line in table.splitlines() if line.startswith("ndi "))
    assert " fail " in row and "limit_cycle_theta_pp_deg" in row


def test_diverging_run_is_marked_and_kept(tmp_path, capsys):
    """Dead elevator on an aircraft made statically unstable: diverges, says when and why, exits 1."""
    path = _write(tmp_path, {**GOOD, "duration_s": 20.0, "failures": [
        {"kind": "elevator_scale", "factor": 0.0, "after_s": 1.0},
        {"kind": "cm_alpha_true", "factor": -3.0, "after_s": 1.0}]})
    out = tmp_path / "res"
    assert main(["run", str(path), "--out", str(out), "--no-plots"]) == 1
    s = json.loads((out / "summary.json").read_text())["controllers"]["ndi"]
    assert s["status"] == "diverged" and 1.0 < s["t_end_s"] < 20.0
    assert "beyond" in s["reason"] or "outside" in s["reason"]
    assert s["jperf"] is None and s["jperf_to_t_end"] > 0
    ts = pd.read_csv(out / "timeseries.csv")
    assert ts.t_s.iloc[-1] == pytest.approx(s["t_end_s"])


def test_every_shipped_scenario_is_valid():
    from harness.scenario import load_scenario

    names = [load_scenario(p).name for p in sorted(SCENARIOS.glob("*.yaml"))]
    for required in ("engine_fail", "elevator_fail", "cm_alpha_error", "velocity_step", "pitch_step_bad_gains",
                     "table3_row1", "table3_row2", "table3_row3", "table3_row4"):
        assert required in names


def test_trim_command_prints_table1(capsys):
    assert main(["trim", "--aircraft", "cessna182"]) == 0
    out = capsys.readouterr().out
    assert "168.806" in out and "213.8" in out and "1.90796" in out
