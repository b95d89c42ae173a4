"""``harness fit-model``: the analytic c172p identified from JSBSim trims like JSBSim.

| test                                 | verifies                                                        |
|--------------------------------------|-----------------------------------------------------------------|
| shipped_c172p_trims_like_jsbsim      | design trim: thrust within 1%, alpha and elevator within 0.1 deg |
| off_design_trims_stay_close          | 140-200 ft/s: thrust within 2%, elevator within 0.12 deg        |
| held_out_points_*                    | points off the fit's grid lines: JSBSim's trim (thrust 2%, alpha,    |
|                                      | elevator 0.1 deg), FGLinearization's short period and phugoid        |
|                                      | frequency (5%), the flown phugoid's damping (0.02)                   |
| fit_reproduces_the_shipped_file      | rerunning the identification gives aircraft_models/data/c172p.yaml |
| cli_writes_a_loadable_file           | the command writes what the analytic plant accepts              |
| closed loop (slow)                   | NDI with the fitted model regulates the JSBSim c172p            |
"""
import math

import pytest

from aircraft_models.aircraft import load_aircraft
from aircraft_models.analytic import AnalyticPlant
from aircraft_models.jsbsim.identify import identify, trim_comparison
from aircraft_models.jsbsim.plant import JSBSimPlant
from aircraft_models.jsbsim.settings import load_jsbsim_data
from aircraft_models.linearise import analytic_modes, jsbsim_modes, jsbsim_phugoid
from aircraft_models.trim import trim_level_flight
from harness.cli.main import main

pytestmark = pytest.mark.jsbsim

V0, H0 = 168.9, 1000.0


@pytest.fixture(scope="module")
def c172p():
    return load_aircraft("c172p")


@pytest.fixture(scope="module")
def fitted():
    return identify("c172p", V0, H0)


def test_shipped_c172p_trims_like_jsbsim(c172p):
    model = trim_level_flight(c172p, V0, H0)
    plant = JSBSimPlant.for_model(c172p)
    try:
        fdm = plant.trim(V0, H0)
    finally:
        plant.close()
    assert model.controls.thrust == pytest.approx(fdm.controls.thrust, rel=0.01)
    assert math.degrees(model.alpha - fdm.alpha) == pytest.approx(0.0, abs=0.1)
    assert math.degrees(model.controls.elevator - fdm.controls.elevator) == pytest.approx(0.0, abs=0.1)


def test_off_design_trims_stay_close(c172p):
    for r in trim_comparison(c172p, [140.0, 150.0, 180.0, 192.8, 200.0], H0):
        assert r["thrust_model"] == pytest.approx(r["thrust_jsbsim"], rel=0.02), r
        assert r["elevator_model"] == pytest.approx(r["elevator_jsbsim"], abs=0.12), r
        assert r["alpha_model"] == pytest.approx(r["alpha_jsbsim"], abs=0.03), r


#: points between the fit's grid lines (its airspeeds 130, 145, ... and altitudes 1000, 2500, ...): never fitted
HELD_OUT = ((137.5, 1750.0), (152.5, 4750.0), (182.5, 3250.0), (195.0, 6250.0))


def test_held_out_points_are_off_the_fit_grid():
    s = load_jsbsim_data("c172p").identification
    for V, h in HELD_OUT:
        assert V not in s.grid_airspeeds_fps and h not in s.grid_altitudes_ft
        assert min(s.grid_airspeeds_fps) < V < max(s.grid_airspeeds_fps)
        assert min(s.grid_altitudes_ft) < h < max(s.grid_altitudes_ft)


@pytest.mark.parametrize("V, h", HELD_OUT)
@pytest.mark.slow
def test_held_out_points_trim_and_linearise_like_jsbsim(c172p, V, h):
    a, j = analytic_modes(c172p, V, h), jsbsim_modes("c172p", V, h)
    ta, tj = a.trim.as_dict(), j.trim.as_dict()
    assert ta["thrust_lbf"] == pytest.approx(tj["thrust_lbf"], rel=0.02)
    assert ta["alpha_deg"] == pytest.approx(tj["alpha_deg"], abs=0.1)
    assert ta["elevator_deg"] == pytest.approx(tj["elevator_deg"], abs=0.1)
    assert a.short_period.wn_rad_s == pytest.approx(j.short_period.wn_rad_s, rel=0.05)
    assert a.short_period.zeta == pytest.approx(j.short_period.zeta, rel=0.05)
    assert a.phugoid.wn_rad_s == pytest.approx(j.phugoid.wn_rad_s, rel=0.05)
    flown, rms = jsbsim_phugoid("c172p", V, h)
    assert rms < 0.05  # ft/s: the flown response is the damped oscillation fitted to it
    assert a.phugoid.zeta == pytest.approx(flown.zeta, abs=0.02)
    assert a.phugoid.wn_rad_s == pytest.approx(flown.wn_rad_s, rel=0.05)


@pytest.mark.slow
@pytest.mark.xdist_group("fit")  # the tests of the fit share one (module fixture `fitted`): one pytest worker
def test_fit_reproduces_the_shipped_file(c172p, fitted):
    a, b = fitted.aircraft.model_dump(), c172p.model_dump()
    for block in ("mass", "geometry", "aero", "actuators", "normalisation", "design_condition"):
        for key, value in a[block].items():
            assert b[block][key] == pytest.approx(value, rel=1e-6, abs=1e-9), f"{block}.{key}"
    for key in ("per_fps", "max_lbf"):  # written to 4 and 2 decimals
        for row_b, row_a in zip(b["propulsion"][key], a["propulsion"][key]):
            assert list(row_b) == pytest.approx(list(row_a), abs=1e-2), key
    assert c172p.jsbsim_model == "c172p"


@pytest.mark.slow
@pytest.mark.xdist_group("fit")
def test_identified_numbers_are_the_c172p(fitted):
    ae, d = fitted.aircraft.aero, fitted.diagnostics
    # the definition's linear terms come back (to the fit's spread); the rest carry the cg arm and prop wash
    assert ae.CL_q == pytest.approx(3.9, rel=0.02) and ae.CL_de == pytest.approx(0.43, rel=0.01)
    assert ae.CL_alphadot == pytest.approx(1.7, rel=1e-3)
    assert ae.Cm_alpha == pytest.approx(-1.94, abs=0.05)  # -1.8 in the definition, plus the lift's arm
    # the elevator's power: -1.122 (qbar + T / A_prop) / qbar by momentum theory (the c172p's qbar-induced
    # of (u + 2 v_i)^2, a 75 in propeller): Cm_de_thrust = -1.122 S / A_prop = -6.36. The fit gives -7.5 and
    # moves the rest to Cm_de (it also carries the moment's other changes with the thrust coefficient); at
    # the design trim's thrust coefficient the two make the -1.36 the elevator has there
    ct = fitted.jsbsim_trim["thrust_lbf"] / (0.5 * 0.0023081 * V0 ** 2 * 174.0)
    assert ae.Cm_de + ae.Cm_de_thrust * ct == pytest.approx(-1.36, abs=0.01)
    assert ae.Cm_de_thrust == pytest.approx(-1.122 * 174.0 / (math.pi * (75 / 24) ** 2), rel=0.25)
    assert fitted.aircraft.geometry.thrust_offset_ft == pytest.approx(-(37.739 - 26.6) / 12, rel=1e-3)
    assert fitted.aircraft.actuators.engine_lag_stages == 2
    assert d["rms_CL"] < 1e-3 and d["rms_Cm"] < 5e-4 and d["engine_fit_max_error_lbf"] < 5.0
    assert not d["skipped"] and len(d["grid"]) == 36


def test_fitted_model_holds_in_the_analytic_plant(c172p):
    plant = AnalyticPlant(c172p)
    tp = plant.trim(V0, H0)
    plant.reset(tp, tp.state)
    for _ in range(500):
        res = plant.step(tp.controls, 0.01)
    assert not res.terminated
    assert res.observation.state.U == pytest.approx(tp.state.U, abs=1e-6)


@pytest.mark.slow
def test_cli_writes_a_loadable_file(tmp_path, fitted, capsys):
    out = tmp_path / "c172p.yaml"
    assert main(["fit-model", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "written:" in text and "168.9" in text
    written = load_aircraft(out).aero.model_dump()
    assert written == pytest.approx(fitted.aircraft.aero.model_dump(), rel=1e-6)  # 7 significant digits


def test_cli_refuses_an_unknown_model(tmp_path, capsys):
    assert main(["fit-model", "--jsbsim-model", "c999", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "unknown JSBSim aircraft 'c999'" in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()


@pytest.mark.slow
def test_ndi_with_the_fitted_model_regulates_the_jsbsim_c172p(tmp_path):
    from harness.run import run_scenario
    from harness.scenario import load_scenario

    path = tmp_path / "c172p_row1.yaml"
    path.write_text("name: c172p_row1\naircraft: c172p\nplant: jsbsim\ntrim: {airspeed_fps: 168.9, altitude_ft: 1000}\n"
                    "duration_s: 45\ndt_s: 0.01\ninitial_offset: {U_fps: 12.5}\ncontrollers: [ndi]\n"
                    "gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}\n")
    outcome = run_scenario(load_scenario(path))
    run = outcome.runs[0]
    assert run.status == "ok", run.reason
    assert abs(run.info["final_U_error_fps"]) < 0.5
    assert abs(run.info["final_theta_error_deg"]) < 0.1
    assert abs(run.channels["plant_phi_deg"]).max() < 1.0  # the lateral hold keeps it longitudinal


def test_cli_never_replaces_what_it_did_not_write(tmp_path, capsys, monkeypatch):
    """Refused before the identification: a file of the user's, a file named after another model."""
    import aircraft_models.jsbsim.identify
    import harness.cli.fit

    monkeypatch.setattr(aircraft_models.jsbsim.identify, "identify",
                        lambda *a: pytest.fail("identified although refused"))
    mine = tmp_path / "c172p.yaml"
    mine.write_text("name: my own c172p\n")
    for args, expected in ((["--out", str(mine)], "not written by harness fit-model"),
                           (["--jsbsim-model", "c182", "--out", str(tmp_path / "c172p.yaml")], "named after the model"),
                           (["--jsbsim-model", "c182", "--out", str(tmp_path)], None)):
        if expected is None:  # a directory: the file is named after the model, and it is new
            assert harness.cli.fit.fit_output(args[-1], "c182") == tmp_path / "c182.yaml"
            continue
        assert main(["fit-model", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and expected in err, err
    assert mine.read_text() == "name: my own c172p\n"


def test_cli_default_is_the_user_data_directory(tmp_path, monkeypatch):
    from aircraft_models.aircraft import DATA_DIR
    from harness.cli.fit import DATA_ENV, fit_output

    monkeypatch.setenv(DATA_ENV, str(tmp_path / "data"))
    assert fit_output(None, "c182") == tmp_path / "data" / "c182.yaml"
    monkeypatch.delenv(DATA_ENV)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert fit_output(None, "c172p").parent != DATA_DIR
    assert fit_output(str(DATA_DIR / "c172p.yaml"), "c172p") == DATA_DIR / "c172p.yaml"  # ours, named: allowed


def test_a_jsbsim_aircraft_is_a_data_file(tmp_path, monkeypatch):
    """The adapter's and identification's numbers are read from data/jsbsim/<model>.yaml: a file naming
    another model, or lacking a field, is refused naming the file and the field."""
    from aircraft_models.jsbsim import settings as js
    from aircraft_models.plant import PlantError

    data = js.load_jsbsim_data("c172p")
    assert data.adapter.fdm_rate_hz == 120.0 and data.envelope.alpha_max_deg == 30.0
    assert set(js.available_jsbsim_models()) >= {"c172p", "c182"}
    bad = (js.JSBSIM_DATA_DIR / "c172p.yaml").read_text().replace("  k_beta: 8.0", "")
    monkeypatch.setattr(js, "JSBSIM_DATA_DIR", tmp_path)
    (tmp_path / "c172p.yaml").write_text(bad)
    js.load_jsbsim_data.cache_clear()
    try:
        with pytest.raises(PlantError, match=r"c172p.yaml: adapter.k_beta: Field required"):
            js.load_jsbsim_data("c172p")
        with pytest.raises(PlantError, match="unknown JSBSim aircraft 'c999'"):
            JSBSimPlant("c999")
    finally:
        js.load_jsbsim_data.cache_clear()


def test_an_aircraft_in_the_user_data_directory_is_found_by_name(tmp_path, monkeypatch):
    """What fit-model writes by default is found by name; a shipped name is never shadowed."""
    from aircraft_models.aircraft import DATA_DIR, DATA_ENV, available_aircraft, load_aircraft

    monkeypatch.setenv(DATA_ENV, str(tmp_path))
    (tmp_path / "my182.yaml").write_text((DATA_DIR / "cessna182.yaml").read_text().replace(
        "name: cessna182", "name: my182"))
    (tmp_path / "cessna182.yaml").write_text("not: an aircraft\n")
    assert load_aircraft("my182").name == "my182"
    assert load_aircraft("cessna182").name == "cessna182"  # the shipped file wins
    assert "my182" in available_aircraft()
