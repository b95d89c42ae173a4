"""``harness fidelity``: the same controllers and model on the analytic plant and on JSBSim, with
per-channel verdicts against tolerances; the exit code follows the verdict."""
import json

import pytest
import yaml

from harness.cli import main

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
