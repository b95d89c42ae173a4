"""``harness fidelity``: the same controllers and model on the analytic plant and on JSBSim, with
per-channel verdicts against tolerances; the exit code follows the verdict."""
import json

import pytest
import yaml

from harness.cli.main import main

BASE = {"name": "fid", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
        "duration_s": 6.0, "dt_s": 0.01, "controllers": ["ndi", "ndi+abc"]}


def _run(tmp_path, *options, **extra):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({**BASE, **extra}))
    out = tmp_path / "fid"
    rc = main(["fidelity", str(path), "--out", str(out), "--no-open-loop", *options])
    report = json.loads((out / "fidelity.json").read_text())
    return rc, report, out


@pytest.mark.jsbsim
def test_held_trim_passes_and_a_step_fails_on_thrust_with_the_exit_code_following(tmp_path):
    """At trim the fitted model and the FDM agree (both hold it); a thrust-hungry velocity step
    exposes the engine dynamics the 3-DOF model lacks: over a tight thrust tolerance it fails, and
    says on which channel, where and by how much."""
    rc, held, out = _run(tmp_path)
    assert rc == 0 and held["verdict"] == "pass"
    row = held["rows"][0]
    assert row["status_analytic"] == row["status_jsbsim"] == "ok"
    assert row["channels"]["U_fps"]["max_abs"] < 0.05 and row["channels"]["theta_deg"]["max_abs"] < 0.01
    assert row["channels"]["U_fps"]["rms"] <= row["channels"]["U_fps"]["max_abs"]
    assert {"ku", "abc_w_velocity"} <= set(held["rows"][1]["channels"])  # the controllers' internals
    assert held["rows"][1]["channels"]["abc_w_velocity"]["verdict"] == "-"  # reported, not judged by default
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3  # states, controls, internals: embedded
    assert "JSBSim - analytic" in (out / "report.md").read_text() or "JSBSim minus analytic" in html
    assert (out / "states.png").exists() and "![states](states.png)" in (out / "report.md").read_text()

    step = {"commands": [{"channel": "U", "time_s": 1.0, "size": 10.0}]}
    rc, tight, _ = _run(tmp_path, "--tolerance", "thrust_lbf=5/2", **step)
    thrust = tight["rows"][0]["channels"]["thrust_lbf"]
    assert rc == 1 and tight["verdict"] == "fail" and thrust["verdict"] == "fail"
    assert thrust["max_abs"] > 5.0 and 1.0 < thrust["t_max_s"] <= 6.0
    assert thrust["tolerance_max"] == 5.0 and thrust["tolerance_rms"] == 2.0
    rc, loose, _ = _run(tmp_path, "--tolerance", "thrust_lbf=500", "--tolerance", "theta_deg=5",
                        "--tolerance", "Q_dps=5", "--tolerance", "ku=1", **step)
    assert rc == 0 and loose["verdict"] == "pass"
    assert loose["rows"][0]["channels"]["ku"]["verdict"] == "pass"


def test_bad_fidelity_input_exits_2(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(BASE))
    assert main(["fidelity"]) == 2
    assert main(["fidelity", str(path), "--tolerance", "thrust_lbf=lots", "--out", str(tmp_path / "o")]) == 2
    assert "--tolerance 'thrust_lbf=lots'" in capsys.readouterr().err
    assert main(["fidelity", "--model", "no_such_aircraft", "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
@pytest.mark.jsbsim
def test_open_loop_report_sets_both_plants_modes_across_the_envelope(tmp_path):
    out = tmp_path / "ol"
    rc = main(["fidelity", "--model", "c172p", "--out", str(out)])
    report = json.loads((out / "fidelity.json").read_text())
    cases = report["open_loop"]
    assert {(c["airspeed_fps"], c["altitude_ft"]) for c in cases} >= {(130.0, 1000.0), (200.0, 1000.0),
                                                                     (130.0, 5000.0), (200.0, 5000.0)}
    assert rc == (0 if report["verdict"] == "pass" else 1)
    for c in cases:
        q = {r["quantity"]: r for r in c["rows"]}
        assert {"thrust_lbf", "alpha_deg", "elevator_deg", "sp_wn_rad_s", "sp_zeta", "ph_wn_rad_s", "ph_zeta"} == set(q)
        # the short period is the aero the fit matched: it agrees everywhere within 5%
        assert q["sp_wn_rad_s"]["verdict"] == "pass", c
        assert c["verdict"] == ("pass" if all(r["verdict"] == "pass" for r in c["rows"]) else "fail")
    html = (out / "report.html").read_text()
    assert "what it verifies" in html and "Case 130 ft/s, 1000 ft" in html and "data:image/png;base64," in html


def test_channel_differences_and_each_runs_own_verdict():
    """RMS and largest difference (with its time and sign) per channel, judged against the tolerance;
    each run's own verdict and failed criteria are carried beside its cost."""
    import math
    from types import SimpleNamespace

    import numpy as np

    from harness.loop.simulate import CHANNELS, RunResult
    from harness.studies.fidelity import _closed_loop_md, closed_loop_rows

    t = np.arange(4) * 0.1

    def run(plant, U, verdict="", criteria=None):
        ch = {c: np.zeros(4) for c in CHANNELS}
        ch["U_fps"] = np.array(U, dtype=float)
        return RunResult("ndi", plant, t, ch, {"ku": np.full(4, 0.2)}, "ok", info={"jperf": 1.0},
                         criteria=criteria or {}, verdict=verdict)

    a = run("analytic", [0, 0, 0, 0], "pass")
    j = run("jsbsim", [0, 1, -3, 1], "fail", {"theta_oscillation": {"value": 0.2, "limit": 0.1, "passed": False}})
    rows = closed_loop_rows(SimpleNamespace(runs=[a]), SimpleNamespace(runs=[j]),
                            {"U_fps": (2.0, 1.0), "W_fps": (1.0, 0.5)})
    u = rows[0]["channels"]["U_fps"]
    assert u["rms"] == math.sqrt(11 / 4) and u["max_abs"] == 3.0
    assert u["t_max_s"] == 0.2 and u["jsbsim_minus_analytic"] == -3.0
    assert u["verdict"] == "fail" and rows[0]["channels"]["W_fps"]["verdict"] == "pass"
    assert rows[0]["channels"]["Q_dps"]["verdict"] == "-"  # no tolerance given: reported, not judged
    assert rows[0]["verdict"] == "fail"
    assert rows[0]["run_verdict_analytic"] == "pass"
    assert rows[0]["run_verdict_jsbsim"] == "fail (theta_oscillation)"
    md = "\n".join(_closed_loop_md(SimpleNamespace(name="x", description="", jsbsim_aircraft="c172p"), rows))
    assert "| ndi | fail | 1 | pass | 1 | fail (theta_oscillation) |" in md


def test_tolerances_come_from_defaults_then_the_scenario_then_the_command_line():
    from types import SimpleNamespace

    from harness.errors import UserError
    from harness.studies.fidelity import CHANNEL_TOLERANCE, parse_tolerances, scenario_tolerances

    sc = SimpleNamespace(name="s", fidelity_tolerance={"thrust_lbf": {"max": 60, "rms": 20}, "ku": {"max": 0.1}})
    tol = parse_tolerances(["ku=0.05"], scenario_tolerances(sc))
    assert tol["thrust_lbf"] == (60.0, 20.0) and tol["ku"] == (0.05, 0.05)
    assert tol["U_fps"] == CHANNEL_TOLERANCE["U_fps"]
    assert scenario_tolerances(SimpleNamespace(name="s")) == CHANNEL_TOLERANCE  # a schema without the field
    with pytest.raises(UserError, match="fidelity_tolerance.U_fps"):
        scenario_tolerances(SimpleNamespace(name="s", fidelity_tolerance={"U_fps": {"max": -1}}))


def test_a_scenario_sets_its_own_fidelity_tolerances(tmp_path):
    """`fidelity_tolerance:` in a scenario file overrides the defaults per channel; bad values are refused."""
    from harness.scenario import ScenarioError, parse_scenario
    from harness.studies.fidelity import scenario_tolerances

    sc = parse_scenario({**BASE, "fidelity_tolerance": {"thrust_lbf": {"max": 60, "rms": 20}, "theta_deg": {"max": 1}}})
    tol = scenario_tolerances(sc)
    assert tol["thrust_lbf"] == (60.0, 20.0) and tol["theta_deg"] == (1.0, 1.0)
    with pytest.raises(ScenarioError, match="fidelity_tolerance"):
        parse_scenario({**BASE, "fidelity_tolerance": {"U_fps": {"max": -1}}})
