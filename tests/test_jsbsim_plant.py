"""The JSBSim plant: trim against bare JSBSim, control mapping, failures in the FDM, conformance, bad input.

| test                                   | verifies                                                           |
|----------------------------------------|--------------------------------------------------------------------|
| trim_equals_bare_jsbsim                | harness trim == JSBSim's own full trim (installed model), bitwise  |
| elevator_command_reproduced            | fcs/elevator-pos-rad == command (0.05 deg), travel limits          |
| thrust_map_matches_fdm_trims           | the (throttle, U) map reproduces JSBSim's trim thrust, 140-200 ft/s |
| commanded_thrust_reproduced            | steady thrust within 2% of the command                             |
| thrust_scale / elevator_scale / cm_alpha | failure factors measured from the FDM's own forces and moments   |
| lateral hold, clock                    | wings level over 5 s; a perturbed reset restarts the FDM clock  |
| (contract)                             | tests/test_plant_contract.py: reset, held trim, determinism, misuse |
| bad input                              | unknown aircraft, untrimmable, missing property, JSBSim raising    |
| fdm_at_its_own_rate                    | control 100 Hz / FDM 200 Hz against 100/100 Hz, stated tolerances  |
| fast_loop_*                            | harness/loop/jsbloop.py against simulate()'s Python loop (1e-9): every  |
|                                        | failure kind and controller, leaving the envelope, JSBSim raising  |
"""
import math
from pathlib import Path

import jsbsim
import numpy as np
import pytest

from aircraft_models.aircraft import load_aircraft
from aircraft_models.failures import PlantFaults
from aircraft_models.jsbsim import properties as jp
from aircraft_models.jsbsim.plant import JSBSimPlant
from aircraft_models.plant import PlantError
from aircraft_models.states import Controls
from aircraft_models.trim import TrimError

pytestmark = pytest.mark.jsbsim

V0, H0 = 168.9, 1000.0


@pytest.fixture(scope="module")
def plant():
    p = JSBSimPlant()
    yield p
    p.close()


@pytest.fixture(scope="module")
def trim(plant):
    return plant.trim(V0, H0)


def bare_trim(model: str, V: float, h: float) -> jsbsim.FGFDMExec:
    """JSBSim's own full trim of the installed model, the way its documentation does it."""
    fdm = jsbsim.FGFDMExec(None)
    fdm.load_model(model)
    fdm["ic/h-sl-ft"], fdm["ic/vt-fps"], fdm["ic/gamma-deg"] = h, V, 0.0
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["simulation/do_simple_trim"] = 1
    return fdm


def fly(plant, trim, command, seconds, dt=0.01, initial=None):
    plant.reset(trim, initial if initial is not None else trim.state)
    res = None
    for _ in range(int(round(seconds / dt))):
        res = plant.step(command, dt)
    return res


# -- trim ---------------------------------------------------------------------------------
@pytest.mark.parametrize("model, V, h", [("c172p", V0, H0), ("c172p", 140.0, 3000.0), ("c172p", 200.0, 500.0),
                                         ("c182", V0, H0)])
def test_trim_equals_bare_jsbsim(model, V, h):
    p = JSBSimPlant(model)
    try:
        tp = p.trim(V, h)
    finally:
        p.close()
    f = bare_trim(model, V, h)
    bare = (f["velocities/u-fps"], f["velocities/w-fps"], f["velocities/q-rad_sec"], f["attitude/theta-rad"],
            f["fcs/elevator-pos-rad"], f["propulsion/engine/thrust-lbs"])
    assert (*tp.state, *tp.controls) == bare  # the sandboxed copy with healthy failure factors is the same FDM
    assert tp.altitude_ft == h and tp.airspeed_fps == pytest.approx(V, rel=1e-9)
    assert tp.residual < 1e-3


def test_trim_is_repeatable_and_silent(plant, trim, capfd):
    again = plant.trim(V0, H0)
    assert again == trim
    with pytest.raises(TrimError):
        plant.trim(40.0, H0)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


@pytest.mark.parametrize("V", [40.0, 300.0])
def test_untrimmable_condition_raises_trim_error(plant, V):
    with pytest.raises(TrimError, match=rf"c172p at {V:g} ft/s.*doesn't appear to be trimmable"):
        plant.trim(V, H0)


# -- control mapping ------------------------------------------------------------------------
@pytest.mark.parametrize("de_deg", [-25.0, -10.0, -1.0, 0.0, 1.0, 4.0, 12.0, 22.0])
def test_elevator_command_reproduced(plant, trim, de_deg):
    res = fly(plant, trim, Controls(math.radians(de_deg), trim.controls.thrust), 0.01)
    assert math.degrees(res.observation.controls.elevator) == pytest.approx(de_deg, abs=0.05)
    assert plant._fdm["fcs/elevator-pos-rad"] == res.observation.controls.elevator


def test_elevator_command_clipped_to_travel(plant, trim):
    for cmd, limit in ((math.radians(40.0), plant.chain.rad_max), (math.radians(-40.0), plant.chain.rad_min)):
        res = fly(plant, trim, Controls(cmd, trim.controls.thrust), 0.01)
        assert res.observation.controls.elevator == pytest.approx(limit, abs=1e-12)
    assert math.degrees(plant.chain.rad_max) == pytest.approx(23.0, abs=0.01)  # c172p: 23 deg down
    assert math.degrees(plant.chain.rad_min) == pytest.approx(-28.0, abs=0.01)  # 28 deg up


@pytest.mark.parametrize("V", [140.0, 170.0, 200.0])
def test_thrust_map_matches_fdm_trims(plant, V):
    f = bare_trim("c172p", V, H0)
    tmap = plant.thrust_map(H0)
    T = f["propulsion/engine/thrust-lbs"]
    assert tmap.thrust_at(f["fcs/throttle-cmd-norm"], f["velocities/u-fps"]) == pytest.approx(T, rel=5e-3)
    throttle = tmap.throttle(T, f["velocities/u-fps"])
    assert throttle == pytest.approx(f["fcs/throttle-cmd-norm"], abs=2e-3)


@pytest.mark.parametrize("V, dT", [(140.0, -60.0), (140.0, 100.0), (170.0, -80.0), (170.0, 80.0), (170.0, 200.0),
                                   (200.0, -60.0), (200.0, 60.0)])
def test_commanded_thrust_reproduced(plant, V, dT):
    tp = plant.trim(V, H0)
    T = tp.controls.thrust + dT
    res = fly(plant, tp, Controls(tp.controls.elevator, T), 6.0)
    assert not res.terminated
    assert res.observation.controls.thrust == pytest.approx(T, rel=0.02)
    assert plant._fdm["propulsion/engine/thrust-lbs"] == pytest.approx(T, rel=0.02)


def test_fdm_clock_tracks_controller(plant, trim):
    fly(plant, trim, trim.controls, 1.0)
    assert plant._fdm.get_sim_time() == pytest.approx(1.0, abs=1e-9)
    assert plant._fdm.get_delta_t() == pytest.approx(0.005)  # 0.01 / ceil(0.01 * 120)
    fly(plant, trim, trim.controls, 0.5, dt=0.025)  # 3 FDM steps of 1/120 s
    assert plant._fdm.get_sim_time() == pytest.approx(0.5, abs=1e-9)
    assert plant._fdm.get_delta_t() == pytest.approx(1 / 120)
    plant._set_substeps(0.01)


# -- failures inside the FDM ----------------------------------------------------------------
def test_thrust_scale_acts_on_the_fdm_thrust(plant, trim):
    plant.reset(trim, trim.state)
    plant.step(trim.controls, 0.01)
    plant.set_faults(PlantFaults(thrust_scale=0.66))
    obs = plant.step(trim.controls, 0.01).observation
    f = plant._fdm
    engine, loss = f["forces/fbx-prop-lbs"], f["forces/fbx-external-lbs"]
    assert (engine + loss) / engine == pytest.approx(0.66, rel=1e-2)
    assert f["moments/m-external-lbsft"] == pytest.approx(-0.34 * f["moments/m-prop-lbsft"], rel=1e-2)
    assert obs.controls.thrust == pytest.approx(engine + loss, rel=1e-9)  # achieved = net thrust on the airframe
    # against an unfailed FDM flown the same way (reset starts healthy): net thrust 0.66 of it
    healthy = fly(plant, trim, trim.controls, 1.0).observation.controls.thrust
    plant.reset(trim, trim.state)
    plant.set_faults(PlantFaults(thrust_scale=0.66))
    for _ in range(100):
        failed = plant.step(trim.controls, 0.01).observation.controls.thrust
    assert failed / healthy == pytest.approx(0.66, rel=1e-2)


def _pitching_moments(plant, trim, *elevators_rad):
    """The FDM's aerodynamic pitching moment and its elevator term at the trim state, per elevator
    (alpha-dot terms off: run_ic evaluates alpha-dot from the previous evaluation's accelerations)."""
    f = plant._fdm
    f["ident/alphadot-scale"] = 0.0
    out = []
    for de in elevators_rad:
        f["fcs/elevator-cmd-norm"] = plant.chain.norm(de) - plant._pitch_trim
        f.run_ic()
        out.append((f["moments/m-aero-lbsft"], f["aero/coefficient/Cmde"]))
    return out


def test_elevator_scale_halves_the_elevator_moment(plant, trim):
    de = (0.0, math.radians(5.0))
    plant.reset(trim, trim.state)
    (m0, _), (m1, cmde1) = _pitching_moments(plant, trim, *de)
    plant.set_faults(PlantFaults(elevator_scale=0.5))
    (n0, _), (n1, cmde1_failed) = _pitching_moments(plant, trim, *de)
    plant.set_faults(PlantFaults(elevator_scale=1.0))
    assert cmde1_failed / cmde1 == pytest.approx(0.5, rel=1e-12)
    assert (n1 - n0) / (m1 - m0) == pytest.approx(0.5, rel=1e-6)
    # the surface itself still goes where commanded
    assert plant._fdm["fcs/elevator-pos-rad"] == pytest.approx(de[1], abs=1e-12)


def _static_cm_alpha(plant, trim, factor):
    """dCm/dalpha about the cg from the FDM's aerodynamic moment, alpha-dot terms off; and the
    definition's Cmalpha function's own slope."""
    plant.reset(trim, trim.state)
    plant.set_faults(PlantFaults(cm_alpha_scale=factor))
    f, V = plant._fdm, trim.airspeed_fps
    f["ident/alphadot-scale"] = 0.0
    total, function = [], []
    for a in (trim.alpha - 0.01, trim.alpha + 0.01):
        f["ic/u-fps"], f["ic/w-fps"] = V * math.cos(a), V * math.sin(a)
        f.run_ic()
        qSc = f["aero/qbar-psf"] * f["metrics/Sw-sqft"] * f["metrics/cbarw-ft"]
        total.append(f["moments/m-aero-lbsft"] / qSc)
        function.append(f["aero/coefficient/Cmalpha"] / qSc)
    return (total[1] - total[0]) / 0.02, (function[1] - function[0]) / 0.02


@pytest.mark.parametrize("factor", [0.5, 0.0, 1.5])
def test_cm_alpha_true_scales_the_whole_static_cm_alpha(plant, trim, factor):
    healthy, fn = _static_cm_alpha(plant, trim, 1.0)
    failed, fn_failed = _static_cm_alpha(plant, trim, factor)
    assert fn == pytest.approx(-1.8, rel=1e-9)  # c172p's Cmalpha function...
    assert healthy == pytest.approx(fn + plant.cm_alpha_arm(V0, H0), rel=1e-6)  # ...plus the lift's arm
    assert plant.cm_alpha_arm(V0, H0) == pytest.approx(-0.136, abs=0.005)
    assert fn_failed == pytest.approx(factor * fn, rel=1e-9)
    assert failed == pytest.approx(factor * healthy, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("faults", [PlantFaults(mass_scale=1.2), PlantFaults(iyy_scale=0.5),
                                    PlantFaults(mass_scale=0.9, iyy_scale=1.5)])
def test_mass_and_inertia_faults_change_the_fdms_mass_properties(plant, trim, faults):
    plant.reset(trim, trim.state)
    fdm = plant._fdm
    w0, iyy0, ixx0, cg0 = (fdm["inertia/weight-lbs"], fdm["inertia/iyy-slugs_ft2"], fdm["inertia/ixx-slugs_ft2"],
                           [fdm[f"inertia/cg-{a}-in"] for a in "xyz"])
    plant.set_faults(faults)
    plant.step(trim.controls, 0.01)
    assert fdm["inertia/weight-lbs"] == pytest.approx(faults.mass_scale * w0, rel=1e-6)  # less a step of fuel
    assert fdm["inertia/iyy-slugs_ft2"] == pytest.approx(faults.iyy_scale * iyy0, rel=1e-6)
    assert fdm["inertia/ixx-slugs_ft2"] == pytest.approx(ixx0, rel=1e-6)
    assert [fdm[f"inertia/cg-{a}-in"] for a in "xyz"] == pytest.approx(cg0, abs=1e-6)


def test_cl_alpha_fault_scales_the_lifts_alpha_variation(plant, trim):
    plant.reset(trim, trim.state)
    fdm = plant._fdm
    lift0 = fdm["aero/coefficient/CLwbh"]
    assert fdm["aero/coefficient/CLalpha-failure"] == 0.0
    plant.set_faults(PlantFaults(cl_alpha_scale=1.5))
    plant.step(trim.controls, 0.01)
    alpha, qS = fdm["aero/alpha-rad"], fdm["aero/qbar-psf"] * fdm["metrics/Sw-sqft"]
    # c172p CLwbh table: 0.25 at alpha 0, 0.73 at 0.09 rad (linear between, kCLge 1 at altitude)
    expected = 0.5 * qS * (0.73 - 0.25) / 0.09 * alpha
    assert fdm["aero/coefficient/CLalpha-failure"] == pytest.approx(expected, rel=1e-3)
    assert abs(lift0) > 0


def test_reset_starts_healthy(plant, trim):
    plant.reset(trim, trim.state)
    plant.set_faults(PlantFaults(elevator_scale=0.5))
    plant.reset(trim, trim.state)
    assert plant._fdm["failures/elevator-scale"] == 1.0
    fresh = JSBSimPlant()
    try:
        with pytest.raises(PlantError, match="before reset"):
            fresh.set_faults(PlantFaults(thrust_scale=0.5))
    finally:
        fresh.close()


# -- bad input ------------------------------------------------------------------------------
def test_unknown_aircraft_is_refused():
    with pytest.raises(PlantError, match="unknown JSBSim aircraft 'c999'.*c172p"):
        JSBSimPlant("c999")


def test_missing_property_is_named(monkeypatch, trim):
    monkeypatch.setitem(jp.PROPERTIES, "U", "velocities/u-fsp")
    p = JSBSimPlant()
    try:
        with pytest.raises(PlantError, match="lacks property velocities/u-fsp"):
            p.reset(trim, trim.state)
    finally:
        p.close()


class _Raising:
    """An FDM whose run() raises, as JSBSim does on an internal error."""

    def __init__(self, fdm):
        self._fdm = fdm

    def run(self):
        raise jsbsim.BaseError("integration failed")

    def __getattr__(self, name):
        return getattr(self._fdm, name)


def test_jsbsim_raising_mid_run_is_a_plant_error(plant, trim):
    plant.reset(trim, trim.state)
    plant._fdm = _Raising(plant._fdm)
    with pytest.raises(PlantError, match="JSBSim raised at t = 0.000 s.*integration failed"):
        plant.step(trim.controls, 0.01)


def test_plant_error_mid_run_fails_the_run_keeping_the_log(trim):
    from harness.loop.simulate import ReferenceSchedule, simulate
    from harness.run import controller_model

    class Breaking(JSBSimPlant):
        def step(self, command, dt):
            if self._fdm.get_sim_time() >= 0.5 - 1e-9:
                raise PlantError("JSBSim raised at t = 0.500 s: boom")
            return super().step(command, dt)

    from .conftest import build_controller

    c182 = load_aircraft("cessna182")
    p = Breaking()
    try:
        r = simulate(p, build_controller("ndi"), controller_model(c182, V0, H0), trim, trim.state,
                     ReferenceSchedule(trim), 2.0, 0.01)
    finally:
        p.close()
    assert r.status == "failed" and "boom" in r.reason
    assert len(r.t) == 51 and np.isfinite(r.channels["U_fps"]).all()
    assert "plant_phi_deg" in r.channels


# -- model selection -----------------------------------------------------------------------
@pytest.mark.slow
def test_for_model_picks_the_named_jsbsim_model():
    c182 = load_aircraft("cessna182")
    p = JSBSimPlant.for_model(c182)
    q = JSBSimPlant.for_model(c182.model_copy(update={"jsbsim_model": "c182"}))
    try:
        assert p.model == "c172p" and q.model == "c182"
        tp = q.trim(V0, H0)
        res = fly(q, tp, tp.controls, 1.0)
        assert not res.terminated
    finally:
        p.close()
        q.close()


@pytest.mark.slow
def test_close_ends_the_plant_and_the_shared_copy_goes_at_exit(tmp_path):
    """close() ends the plant; the aircraft copy the process's plants share is removed when the process ends."""
    import subprocess
    import sys

    p = JSBSimPlant()
    p.close()
    with pytest.raises(PlantError, match="after close"):
        p.trim(V0, H0)
    with pytest.raises(PlantError, match="after close"):
        p.reset(p_trim := JSBSimPlant().trim(V0, H0), p_trim.state)
    code = ("from aircraft_models.jsbsim.plant import JSBSimPlant\n"
            "p = JSBSimPlant(); q = JSBSimPlant(); assert p._aircraft_dir == q._aircraft_dir\n"
            "p.close(); assert (q._aircraft_dir / 'c172p' / 'c172p.xml').is_file(); print(q._aircraft_dir)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=Path(__file__).parents[1],
                         timeout=120)
    assert out.returncode == 0, out.stderr
    d = Path(out.stdout.strip())
    assert d.name == "aircraft" and not d.parent.exists()


def test_a_changed_definition_gets_its_own_copy(monkeypatch, tmp_path):
    """Plants share the copy of an unchanged installed definition; once a file of it changes, a new plant
    loads a copy of the changed one (the earlier copy is left to the plants made before)."""
    import shutil

    from aircraft_models.jsbsim import plant as jplant

    root = tmp_path / "root"
    shutil.copytree(jplant.ROOT_DIR / "aircraft" / "c172p", root / "aircraft" / "c172p")
    monkeypatch.setattr(jplant, "ROOT_DIR", root)
    a, b = JSBSimPlant(), JSBSimPlant()
    xml = root / "aircraft" / "c172p" / "c172p.xml"
    xml.write_text(xml.read_text().replace("<fdm_config ", '<fdm_config edited="yes" ', 1))
    c = JSBSimPlant()
    try:
        assert a._aircraft_dir == b._aircraft_dir != c._aircraft_dir
        assert 'edited="yes"' in (c._aircraft_dir / "c172p" / "c172p.xml").read_text()
        assert 'edited="yes"' not in (a._aircraft_dir / "c172p" / "c172p.xml").read_text()
    finally:
        for p in (a, b, c):
            p.close()


def test_a_run_from_the_trimmed_fdm_flies_as_from_a_fresh_one():
    """reset() after trim() flies the FDM the trim left (not loaded and trimmed again): the same
    observations, step for step, as a run whose reset loads and trims a fresh FDM, through a failure."""
    from aircraft_models.jsbsim import plant as jplant

    def flown(pooled: bool) -> np.ndarray:
        p = JSBSimPlant(fdm_rate_hz=200.0)
        try:
            tp = p.trim(V0, H0)
            key = p._pristine_key(V0, H0)
            if not pooled:
                del jplant._PRISTINE[key]
            trimmed = jplant._PRISTINE.get(key)
            p.reset(tp, tp.state)
            assert (p._fdm is trimmed) == pooled and key not in jplant._PRISTINE
            rows = []
            for k in range(300):
                if k == 100:
                    p.set_faults(PlantFaults(thrust_scale=0.7, mass_scale=1.1))
                obs = p.step(Controls(tp.controls.elevator + 0.01 * math.sin(0.05 * k), tp.controls.thrust), 0.01)
                s = obs.observation
                rows.append((*s.state, s.Udot, s.Qdot, *s.controls))
            return np.array(rows)
        finally:
            p.close()

    a, b = flown(True), flown(False)
    assert np.allclose(a, b, rtol=1e-12, atol=1e-12), np.abs(a - b).max()


@pytest.mark.jsbsim
@pytest.mark.slow
def test_engine_fail_flies_on_jsbsim_with_every_controller_ok(tmp_path, capsys):
    """`harness run scenarios/engine_fail.yaml --plant jsbsim` writes the same outputs as the analytic plant."""
    import json

    import pandas as pd

    from harness.cli.main import main

    scenario = Path(__file__).parents[1] / "scenarios" / "engine_fail.yaml"
    out = tmp_path / "res"
    code = main(["run", str(scenario), "--plant", "jsbsim", "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    # exit 0 exactly when every run is ok and passes its criteria, 3 when none fails but one is undetermined
    verdicts = {c: s["verdict"] for c, s in summary["controllers"].items()}
    assert code == (0 if set(verdicts.values()) == {"pass"} else
                    3 if set(verdicts.values()) <= {"pass", "undetermined"} else 1), verdicts
    assert summary["plant"] == "jsbsim"
    from harness.scenario import load_scenario

    assert {c: s["status"] for c, s in summary["controllers"].items()} == dict.fromkeys(
        load_scenario(scenario).controllers, "ok")
    ts = pd.read_csv(out / "timeseries.csv")
    assert {"U_fps", "theta_deg", "thrust_lbf", "ku", "abc_w_velocity", "plant_phi_deg"} <= set(ts.columns)
    for png in ("response.png", "telemetry.png"):
        assert (out / png).exists()
    # the adaptive SNAC-NDI holds the command through the engine failure inside the FDM
    assert abs(summary["controllers"]["snac_ndi+abc"]["final_U_error_fps"]) < 0.5


# -- the FDM at its own rate ------------------------------------------------------------------
def _rate_runs(fdm_rate_hz):
    from harness.run import run_scenario
    from harness.scenario import parse_scenario

    sc = parse_scenario({"name": "rate", "aircraft": "c172p", "plant": "jsbsim", "duration_s": 10.0, "dt_s": 0.01,
                         "trim": {"airspeed_fps": V0, "altitude_ft": H0}, "controllers": ["ndi", "snac_ndi+abc"],
                         "commands": [{"channel": "U", "time_s": 1.0, "size": 5.0},
                                      {"channel": "theta", "time_s": 4.0, "size": 1.0}],
                         "jsbsim": {"fdm_rate_hz": fdm_rate_hz}})
    runs = run_scenario(sc).runs
    assert all(r.status == "ok" for r in runs), [r.reason for r in runs]
    return runs


@pytest.mark.slow
def test_fdm_at_its_own_rate():
    """Control at 100 Hz, the FDM at 200 Hz (commands held between) against the FDM at the control rate:
    the same flight within U 0.02 ft/s, theta 0.02 deg, Q 0.1 deg/s, elevator 0.02 deg, thrust 0.5 lbf and
    Jperf 0.5% (measured: 0.0023 ft/s, 0.0053 deg, 0.015 deg/s, 0.0033 deg, 0.13 lbf, 0.06%). Unset, the
    rate is the nominal one rounded up to a whole multiple: 200 Hz at dt 0.01 s, today's runs."""
    at_200, at_100, unset = _rate_runs(200.0), _rate_runs(100.0), _rate_runs(None)
    tol = {"U_fps": 0.02, "theta_deg": 0.02, "Q_dps": 0.1, "elevator_deg": 0.02, "thrust_lbf": 0.5}
    for a, b, c in zip(at_200, at_100, unset):
        for ch, t in tol.items():
            assert np.max(np.abs(a.channels[ch] - b.channels[ch])) < t, (a.controller, ch)
            np.testing.assert_allclose(a.channels[ch], c.channels[ch], rtol=0, atol=1e-9)
        assert a.info["jperf"] == pytest.approx(b.info["jperf"], rel=5e-3)


def test_fdm_rate_must_be_a_multiple_of_the_control_rate():
    from harness.scenario import ScenarioError, parse_scenario

    base = {"name": "x", "aircraft": "c172p", "plant": "jsbsim", "duration_s": 1.0, "dt_s": 0.01,
            "trim": {"airspeed_fps": V0, "altitude_ft": H0}, "controllers": ["ndi"]}
    with pytest.raises(ScenarioError, match=r"jsbsim.fdm_rate_hz 150 is not a whole multiple .* 100 Hz"):
        parse_scenario({**base, "jsbsim": {"fdm_rate_hz": 150.0}})
    p = JSBSimPlant(fdm_rate_hz=150.0, control_dt_s=0.02)  # 3 FDM steps per control step
    try:
        tp = p.trim(V0, H0)
        p.reset(tp, tp.state)
        p.step(tp.controls, 0.02)
        with pytest.raises(PlantError, match="150 Hz is not a whole multiple of the control rate 100 Hz"):
            p.step(tp.controls, 0.01)  # realigning to another control step checks again
    finally:
        p.close()


# -- the fast loop (harness/loop/jsbloop.py) --------------------------------------------------------
def _two_ways(monkeypatch, spec, env):
    """The scenario's runs, then again with ``env`` set to "0"; the progress each way reported the same, call by
    call; and the plans harness.loop.jsbloop.fly flew, both ways in order."""
    import harness.loop.jsbloop
    from harness.run import run_scenario
    from harness.scenario import parse_scenario

    sc = parse_scenario({"name": "fast", "aircraft": "c172p", "plant": "jsbsim", "dt_s": 0.01,
                         "trim": {"airspeed_fps": V0, "altitude_ft": H0}, **spec})
    flown = []
    fly = harness.loop.jsbloop.fly
    monkeypatch.setattr(harness.loop.jsbloop, "fly", lambda p, *a, **k: flown.append(p) or fly(p, *a, **k))
    steps: dict[str, list[int]] = {"first": [], "second": []}
    first = run_scenario(sc, progress=steps["first"].append).runs
    monkeypatch.setenv(env, "0")
    second = run_scenario(sc, progress=steps["second"].append).runs
    assert steps["first"] == steps["second"]  # the progress reported, call by call
    return first, second, flown


def _fast_and_python(monkeypatch, spec):
    """The scenario's runs through the fast JSBSim loop and through simulate()'s Python loop."""
    from harness.loop.simulate import FAST_PATH_ENV

    fast, slow, flown = _two_ways(monkeypatch, spec, FAST_PATH_ENV)
    assert len(flown) == len(fast)  # every run took the fast loop (and none the second way)
    return fast, slow


def _assert_same_runs(fast, slow):
    for a, b in zip(fast, slow):
        assert (a.status, a.reason, a.t_end, list(a.channels), list(a.telemetry)) == \
            (b.status, b.reason, b.t_end, list(b.channels), list(b.telemetry)), a.controller
        for c in a.channels:
            np.testing.assert_allclose(a.channels[c], b.channels[c], rtol=0, atol=1e-9, err_msg=f"{a.controller} {c}")
        for c in a.telemetry:
            np.testing.assert_allclose(a.telemetry[c], b.telemetry[c], rtol=0, atol=1e-9, err_msg=f"{a.controller} {c}")
        assert a.info["jperf"] == pytest.approx(b.info["jperf"], rel=1e-9, nan_ok=True)


@pytest.mark.slow
def test_fast_loop_flies_as_the_python_loop_through_every_failure(monkeypatch):
    """The fast loop (property reads, one compiled call, the FDM's sub-steps) against simulate()'s Python loop
    (the plant's step, the controller classes): every channel and telemetry within 1e-9 (measured: equal),
    through plant failures of every elevator kind and thrust, a ramp (a failure changing with time) and a model
    error, for every controller and corrector reading it flies and the regulators (SNAC, LQR); same status, reason
    and end."""
    fast, slow = _fast_and_python(monkeypatch, {
        "duration_s": 6.0, "jsbsim": {"fdm_rate_hz": 200.0},
        "controllers": ["ndi", "ndi+abc_desired", "snac_ndi+abc", "snac_ndi_offset", "snac_ndi_sensed+abc", "snac",
                        "lqr"],
        "commands": [{"channel": "U", "time_s": 0.5, "size": 5.0}, {"channel": "theta", "time_s": 2.0, "size": 1.0}],
        "failures": [{"kind": "thrust_ramp", "factor": 0.6, "duration_s": 1.0, "after_s": 0.0},
                     {"kind": "elevator_rate_limit", "rate_dps": 2.0, "after_s": 1.5},
                     {"kind": "elevator_offset", "offset_deg": 0.5, "after_s": 2.5},
                     {"kind": "cm_q_estimate", "factor": 0.5, "after_s": 3.0},
                     {"kind": "elevator_stuck", "after_s": 4.5}]})
    assert {r.status for r in fast} == {"ok"}
    _assert_same_runs(fast, slow)


@pytest.mark.slow
def test_fast_loop_flies_sensors_and_atmosphere_as_the_python_loop(monkeypatch):
    """The layer on the fast loop: noisy, biased, delayed, quantised sensors (with an onset), air data in the
    FDM's steady wind, a 1-cosine gust and its Dryden turbulence started at their times: the Python loop's runs."""
    fast, slow = _fast_and_python(monkeypatch, {
        "duration_s": 5.0, "seed": 3, "jsbsim": {"fdm_rate_hz": 200.0},
        "controllers": ["ndi+abc", "snac_ndi+abc", "snac_ndi_sensed+abc_desired"],
        "commands": [{"channel": "theta", "time_s": 0.5, "size": 1.0}],
        "sensors": [{"signal": "U", "noise_sigma": 0.2, "quantum": 0.1},
                    {"signal": "Q", "bias": 0.1, "noise_sigma": 0.05}, {"signal": "theta", "delay_s": 0.03},
                    {"signal": "Qdot", "noise_sigma": 0.2, "after_s": 2.0}],
        "atmosphere": {"wind": {"headwind_fps": 10.0}, "gusts": [{"time_s": 1.0, "length_s": 1.0, "w_fps": 4.0}],
                       "turbulence": {"intensity": "light", "after_s": 2.5}}})
    assert {r.status for r in fast} == {"ok"}
    assert "theta_sensed_deg" in fast[0].channels and "wind_w_fps" in fast[0].channels
    _assert_same_runs(fast, slow)


def test_fast_loop_ends_a_run_as_the_python_loop_does(monkeypatch):
    """A run leaving the envelope (the elevator stuck at 20 deg down: theta passes -60 deg) with the approximate
    inverse at control 50 Hz, FDM 200 Hz: the same end, reason and last logged row on both loops."""
    fast, slow = _fast_and_python(monkeypatch, {
        "duration_s": 14.0, "dt_s": 0.02, "jsbsim": {"fdm_rate_hz": 200.0}, "ndi": {"inverse": "approximate"},
        "controllers": ["ndi", "snac_ndi+abc"],
        "failures": [{"kind": "elevator_stuck", "position_deg": 20.0, "after_s": 7.0}]})
    assert [r.status for r in fast] == ["diverged", "diverged"], [r.reason for r in fast]
    assert all(r.t_end > 10.0 for r in fast)  # past step 500: a progress report on the way
    _assert_same_runs(fast, slow)


def test_fast_loop_reports_jsbsim_raising_as_a_failed_run(monkeypatch, trim):
    """JSBSim raising inside the fast loop's sub-steps fails the run with the plant's message, the log kept."""
    from harness.loop.simulate import ReferenceSchedule, simulate
    from harness.run import controller_model

    from .conftest import build_controller

    class Breaking(_Raising):
        def run(self):
            if self._fdm.get_sim_time() >= 0.5 - 1e-9:
                raise RuntimeError("integration failed")
            return self._fdm.run()

    p = JSBSimPlant()
    real = JSBSimPlant.reset

    def reset(self, *a):
        obs = real(self, *a)
        self._fdm = Breaking(self._fdm)
        return obs
    monkeypatch.setattr(JSBSimPlant, "reset", reset)
    import harness.loop.jsbloop

    flown = []
    fly = harness.loop.jsbloop.fly
    monkeypatch.setattr(harness.loop.jsbloop, "fly", lambda jp, *a, **k: flown.append(jp) or fly(jp, *a, **k))
    try:
        c172 = load_aircraft("c172p")
        r = simulate(p, build_controller("snac_ndi+abc", "c172p"), controller_model(c172, V0, H0), trim, trim.state,
                     ReferenceSchedule(trim), 2.0, 0.01)
    finally:
        p.close()
    assert flown and r.status == "failed"
    assert "JSBSim raised at t = 0.500 s: RuntimeError: integration failed" in r.reason
    assert len(r.t) == 51 and np.isfinite(r.channels["U_fps"]).all() and "plant_phi_deg" in r.channels


# -- JSBSim called from compiled code (aircraft_models/jsbsim/native.py) ------------------------------
def _native_and_binding(monkeypatch, spec):
    """The scenario's runs with the fast loop calling JSBSim from compiled code, then through the binding
    (``HARNESS_JSBSIM_NATIVE=0``), and whether each way's plans had the pointer table."""
    from aircraft_models.jsbsim.native import NATIVE_ENV

    native, binding, flown = _two_ways(monkeypatch, spec, NATIVE_ENV)
    return native, binding, [p.view.native is not None for p in flown]


def _assert_bit_for_bit(a_runs, b_runs):
    for a, b in zip(a_runs, b_runs):
        assert (a.status, a.reason, a.t_end) == (b.status, b.reason, b.t_end), a.controller
        for d in ("channels", "telemetry"):
            x, y = getattr(a, d), getattr(b, d)
            assert list(x) == list(y)
            for c in x:
                np.testing.assert_array_equal(x[c], y[c], err_msg=f"{a.controller} {c}")


def test_jsbsim_called_from_compiled_code_flies_as_the_binding_to_the_bit(monkeypatch):
    """The FDM's steps and the property reads and writes made from the compiled loop (pointers into the
    binding's objects) against the same loop through the binding: every channel and telemetry column equal, bit
    for bit, through a thrust ramp, an elevator rate limit and a model error falling due mid-run (the compiled
    calls end at each), to a run's end past several progress reports (the calls end at each report)."""
    native, binding, tables = _native_and_binding(monkeypatch, {
        "duration_s": 12.0, "jsbsim": {"fdm_rate_hz": 200.0}, "controllers": ["ndi", "snac_ndi+abc"],
        "commands": [{"channel": "U", "time_s": 0.5, "size": 5.0}, {"channel": "theta", "time_s": 2.0, "size": 1.0}],
        "failures": [{"kind": "thrust_ramp", "factor": 0.6, "duration_s": 1.0, "after_s": 3.0},
                     {"kind": "elevator_rate_limit", "rate_dps": 2.0, "after_s": 6.01},
                     {"kind": "cm_q_estimate", "factor": 0.5, "after_s": 7.33}]})
    assert tables == [True, True, False, False]
    assert {r.status for r in native} == {"ok"}
    _assert_bit_for_bit(native, binding)


def test_jsbsim_called_from_compiled_code_starts_gusts_and_turbulence_as_the_binding(monkeypatch):
    """In the FDM's wind, two 1-cosine gusts and its turbulence (the steps that start one flown through Python,
    the plant starting it; the steps between in the compiled calls), with noisy sensors: the binding's runs to
    the bit."""
    native, binding, tables = _native_and_binding(monkeypatch, {
        "duration_s": 8.0, "seed": 5, "jsbsim": {"fdm_rate_hz": 200.0}, "controllers": ["snac_ndi+abc"],
        "commands": [{"channel": "theta", "time_s": 0.5, "size": 1.0}],
        "sensors": [{"signal": "U", "noise_sigma": 0.2}, {"signal": "theta", "delay_s": 0.03}],
        "atmosphere": {"wind": {"headwind_fps": 10.0},
                       "gusts": [{"time_s": 1.003, "length_s": 1.0, "w_fps": 4.0},
                                 {"time_s": 3.0, "length_s": 0.5, "u_fps": 3.0}],
                       "turbulence": {"intensity": "light", "after_s": 5.5}}})
    assert tables == [True, False]
    assert native[0].status == "ok" and np.ptp(native[0].channels["wind_w_fps"][700:]) > 1.0  # turbulent
    _assert_bit_for_bit(native, binding)


def test_jsbsim_ending_the_simulation_fails_the_run_the_same_either_way(monkeypatch):
    """JSBSim ending the simulation (``simulation/terminate``: its Run() answers false) in the compiled calls
    fails the run with the binding's message and log."""
    real = JSBSimPlant.reset

    def reset(self, *a):
        obs = real(self, *a)
        self._fdm["simulation/terminate"] = 1.0
        return obs
    monkeypatch.setattr(JSBSimPlant, "reset", reset)
    native, binding, tables = _native_and_binding(monkeypatch, {"duration_s": 1.0, "controllers": ["snac_ndi+abc"]})
    assert tables == [True, False]
    assert native[0].status == "failed" and "JSBSim stopped the simulation at t = 0.005 s" in native[0].reason
    _assert_bit_for_bit(native, binding)


def test_the_pointer_table_is_taken_only_from_the_bindings_own_objects(plant, trim, monkeypatch):
    """Not from an FDM standing in for JSBSim's (a wrapper: the loop calls it through Python, as the tests that
    make JSBSim raise need), nor with ``HARNESS_JSBSIM_NATIVE=0``; from the real FDM, the nodes' values read
    through it are the binding's."""
    from aircraft_models.jsbsim import native
    from aircraft_models.jsbsim.compiled import READS, WRITES
    from aircraft_models.jsbsim.properties import PROPERTIES

    plant.reset(trim, trim.state)
    fdm = plant._fdm
    pm = fdm.get_property_manager()
    reads, writes = [pm.get_node(PROPERTIES[r]) for r in READS], [pm.get_node(PROPERTIES[r]) for r in WRITES]
    table = native.pointers(fdm, reads, writes)
    assert table is not None and plant.compiled_view(0.01).native is not None
    s = np.zeros(len(reads))
    native.read(table, s, 0, len(reads))
    assert s.tolist() == [n.get_double_value() for n in reads]
    assert native.pointers(_Raising(fdm), reads, writes) is None
    monkeypatch.setenv(native.NATIVE_ENV, "0")
    assert native.pointers(fdm, reads, writes) is None and plant.compiled_view(0.01).native is None
