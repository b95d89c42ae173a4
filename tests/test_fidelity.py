"""``harness fidelity``: the same controllers and model on the analytic plant and on JSBSim."""
import json

import pytest
import yaml

from harness.cli import main

BASE = {"name": "fid", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
        "duration_s": 6.0, "dt_s": 0.01, "controllers": ["ndi"]}


def _run(tmp_path, **extra):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({**BASE, **extra}))
    out = tmp_path / "fid"
    assert main(["fidelity", str(path), "--out", str(out)]) == 0
    return json.loads((out / "fidelity.json").read_text())["rows"][0], out


@pytest.mark.jsbsim
def test_held_trim_agrees_and_a_step_parts_the_plants(tmp_path, capsys):
    """At trim the fitted model and the FDM agree (both hold it); a thrust-hungry velocity step
    exposes the engine dynamics the 3-DOF model lacks, and the report says where."""
    held, out = _run(tmp_path)
    assert held["status_analytic"] == held["status_jsbsim"] == "ok"
    assert abs(held["worst"]["U_fps"]["jsbsim_minus_analytic"]) < 0.05
    assert abs(held["worst"]["theta_deg"]["jsbsim_minus_analytic"]) < 0.01
    assert (out / "fidelity.md").exists() and (out / "response.png").exists()
    step, _ = _run(tmp_path, commands=[{"channel": "U", "time_s": 1.0, "size": 10.0}])
    assert abs(step["worst"]["thrust_lbf"]["jsbsim_minus_analytic"]) > 5.0
    assert 1.0 < step["worst"]["thrust_lbf"]["t_s"] <= 6.0
