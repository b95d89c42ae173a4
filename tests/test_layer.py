"""The layer between plant and controller: failures, sensors, atmosphere, seed.

| test | what it shows, from the plant's own outputs |
|---|---|
| every_failure_kind_flies | each kind parses and a run with it completes on the analytic plant |
| stuck / rate limit / offset | the surface holds, moves no faster than declared, sits offset |
| thrust_ramp / engine_out | net thrust follows the ramp; zero after engine out |
| estimate_kinds_change_the_model_only | ``*_estimate`` never reaches the plant, ``*_true`` only the plant |
| sensors_* | bias, delay, quantum, noise as declared; the true state is still logged |
| sensor_tables_* | a started run's stage gives a fresh one's draws, each entry's stream; shared by the runs |
| dryden_* | sigma and Welch PSD of each intensity against MIL-F-8785C |
| seed_* | same seed bit-identical, another seed different |
| jsbsim_* | the same on JSBSim (its own wind, gust and turbulence) |
"""
import math

import numpy as np
import pytest

from aircraft_models.aircraft import load_aircraft
from aircraft_models.analytic import AnalyticPlant
from aircraft_models.failures import FAILURE_KINDS, HEALTHY, FailureSchedule, ThrustRamp
from aircraft_models.wind import DrydenGenerator, dryden_parameters, dryden_psd
from harness.loop.layer import Layer
from harness.loop.sensors import SensorSpec, SensorStage
from harness.run import run_scenario
from harness.scenario import ScenarioError, parse_scenario

BASE = {"name": "layer", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
        "duration_s": 6.0, "controllers": ["ndi"], "commands": [{"channel": "theta", "time_s": 0.5, "size": 2.0}]}

FIELDS = {"thrust_ramp": {"factor": 0.5, "duration_s": 2.0}, "engine_out": {},
          "elevator_stuck": {}, "elevator_rate_limit": {"rate_dps": 2.0}, "elevator_offset": {"offset_deg": 1.0}}


def _run(plant="analytic", **changes):
    sc = parse_scenario({**BASE, "plant": plant, **changes})
    (run,) = run_scenario(sc).runs
    return run


def _entry(kind, after_s=1.0):
    return {"kind": kind, "after_s": after_s, **FIELDS.get(kind, {"factor": 0.8})}


@pytest.mark.parametrize("kind", FAILURE_KINDS)
def test_every_failure_kind_flies(kind):
    run = _run(failures=[_entry(kind)], duration_s=3.0)
    assert run.status == "ok", run.reason
    assert len(run.t) == 301


def test_old_failure_entries_still_parse_and_bad_ones_name_the_field():
    sc = parse_scenario({**BASE, "failures": [{"kind": "thrust_scale", "factor": 0.66, "after_s": 5.0}]})
    assert sc.failures[0].factor == 0.66
    with pytest.raises(ScenarioError, match=r"failures\.0\.kind: unknown failure kind"):
        parse_scenario({**BASE, "failures": [{"kind": "wing_off", "factor": 1}]})
    with pytest.raises(ScenarioError, match=r"failures\.0\.duration_s"):
        parse_scenario({**BASE, "failures": [{"kind": "thrust_ramp", "factor": 0.5}]})
    with pytest.raises(ScenarioError, match=r"failures\.0\.factor"):
        parse_scenario({**BASE, "failures": [{"kind": "mass_true", "factor": 0.0}]})


def test_stuck_elevator_does_not_move_after_onset():
    run = _run(failures=[_entry("elevator_stuck", 1.0)])
    de = run.channels["elevator_deg"]
    after = run.t >= 1.0 - 1e-9
    assert np.ptp(de[after]) == 0.0
    assert np.ptp(run.channels["elevator_cmd_deg"][after]) > 0.05  # the controller kept commanding
    run = _run(failures=[{"kind": "elevator_stuck", "after_s": 1.0, "position_deg": -3.0}])
    # logged samples are the state reached: the first one after onset is one step later
    np.testing.assert_allclose(run.channels["elevator_deg"][run.t > 1.0 + 1e-9], -3.0, atol=1e-12)


def test_elevator_rate_limit_bounds_the_surface_rate():
    run = _run(failures=[{"kind": "elevator_rate_limit", "rate_dps": 1.0, "after_s": 0.0}])
    rate = np.abs(np.diff(run.channels["elevator_deg"])) / 0.01
    assert rate.max() <= 1.0 * 1.02  # the servo behind the limiter adds nothing faster
    assert rate.max() > 0.9  # and the limit is reached


def test_elevator_offset_sits_on_the_surface(c182, c182_trim):
    plant = AnalyticPlant(c182)
    plant.reset(c182_trim, c182_trim.state)
    healthy = plant.step(c182_trim.controls, 0.01).observation
    plant.reset(c182_trim, c182_trim.state)
    plant.set_faults(HEALTHY.__class__(elevator_offset_rad=math.radians(1.5)))
    faulty = plant.step(c182_trim.controls, 0.01).observation
    assert math.degrees(faulty.controls.elevator - healthy.controls.elevator) == pytest.approx(1.5, rel=1e-9)
    assert faulty.Qdot < healthy.Qdot - 0.01  # trailing edge down: nose down


def test_thrust_ramp_and_engine_out(c182, c182_trim):
    plant = AnalyticPlant(c182)
    plant.reset(c182_trim, c182_trim.state)
    schedule = FailureSchedule([ThrustRamp(kind="thrust_ramp", factor=0.4, duration_s=2.0, after_s=1.0)], c182)
    for k in range(400):
        t = k * 0.01
        faults, _ = schedule.update(t)
        if faults is not None:
            plant.set_faults(faults)
        obs = plant.step(c182_trim.controls, 0.01).observation
        expected = 1.0 + (0.4 - 1.0) * min(max((t - 1.0) / 2.0, 0.0), 1.0)
        assert obs.controls.thrust == pytest.approx(expected * plant._x[6], rel=1e-12)
    run = _run(failures=[_entry("engine_out", 2.0)])
    thrust = run.channels["thrust_lbf"]
    assert np.all(thrust[run.t > 2.0 + 1e-9] == 0.0) and np.all(thrust[run.t <= 2.0 + 1e-9] > 100.0)


@pytest.mark.parametrize("name, field, coefficient", [("cm_alpha", "cm_alpha_scale", ("aero", "Cm_alpha")),
                                                      ("cl_alpha", "cl_alpha_scale", ("aero", "CL_alpha")),
                                                      ("cm_q", "cm_q_scale", ("aero", "Cm_q")),
                                                      ("mass", "mass_scale", ("mass", "weight_lbf")),
                                                      ("iyy", "iyy_scale", ("mass", "iyy_slugft2"))])
def test_estimate_kinds_change_the_model_only(c182, name, field, coefficient):
    from harness.scenario import Scenario

    est, true = (Scenario.model_validate({**BASE, "failures": [{"kind": f"{name}_{w}", "factor": 0.5}]}).failures[0]
                 for w in ("estimate", "true"))
    faults, aircraft = FailureSchedule([est], c182).update(0.0)
    assert faults is None  # the plant stays healthy
    group, key = coefficient
    assert getattr(getattr(aircraft, group), key) == pytest.approx(0.5 * getattr(getattr(c182, group), key))
    faults, aircraft = FailureSchedule([true], c182).update(0.0)
    assert aircraft is None and getattr(faults, field) == 0.5
    healthy, wrong = _run(), _run(failures=[{"kind": f"{name}_estimate", "factor": 0.5}])
    assert not np.array_equal(healthy.channels["elevator_cmd_deg"], wrong.channels["elevator_cmd_deg"])


# -- sensors -----------------------------------------------------------------------------------
def test_sensor_bias_from_onset_and_the_true_state_is_logged():
    run = _run(sensors=[{"signal": "Q", "bias": 0.5, "after_s": 2.0}])
    d = run.channels["Q_sensed_dps"] - run.channels["Q_dps"]
    after = run.t >= 2.0 - 1e-9
    np.testing.assert_allclose(d[after], 0.5, atol=1e-12)
    np.testing.assert_allclose(d[~after], 0.0, atol=1e-12)
    healthy = _run()
    assert not np.allclose(run.channels["Q_dps"], healthy.channels["Q_dps"])  # the controller reacted to the bias


def test_sensor_delay_shifts_the_signal():
    run = _run(sensors=[{"signal": "theta", "delay_s": 0.2}])
    true, sensed = run.channels["theta_deg"], run.channels["theta_sensed_deg"]
    np.testing.assert_array_equal(sensed[20:], true[:-20])


def test_sensor_quantum_quantises():
    run = _run(sensors=[{"signal": "U", "quantum": 0.5}])
    sensed, true = run.channels["U_sensed_fps"], run.channels["U_fps"]
    np.testing.assert_allclose(sensed / 0.5, np.round(sensed / 0.5), atol=1e-9)
    assert np.max(np.abs(sensed - true)) <= 0.25 + 1e-9


def test_sensor_noise_sigma_and_seed():
    a = _run(sensors=[{"signal": "Qdot", "noise_sigma": 0.3}, {"signal": "W", "noise_sigma": 0.2}])
    e = a.channels["Qdot_sensed_dps2"] - a.channels["Qdot_dps2"]
    assert np.std(e) == pytest.approx(0.3, rel=0.1) and abs(np.mean(e)) < 0.05
    assert np.std(a.channels["W_sensed_fps"] - a.channels["W_fps"]) == pytest.approx(0.2, rel=0.1)
    b = _run(sensors=[{"signal": "Qdot", "noise_sigma": 0.3}, {"signal": "W", "noise_sigma": 0.2}])
    c = _run(sensors=[{"signal": "Qdot", "noise_sigma": 0.3}, {"signal": "W", "noise_sigma": 0.2}], seed=1)
    for key in a.channels:
        np.testing.assert_array_equal(a.channels[key], b.channels[key])
    assert not np.array_equal(a.channels["Qdot_sensed_dps2"], c.channels["Qdot_sensed_dps2"])



def test_sensor_tables_of_a_started_stage_are_a_fresh_stages_and_shared_by_the_runs():
    """A started run's stage (sensed once) gives the compiled loop a fresh stage's draws (each entry's own
    stream, SeedSequence(seed, spawn_key=(1, i))), then senses no more; the layer's other runs get the same
    tables, and a run after them on the Python loop a fresh stage's senses.
    Two entries on one signal, one without noise, check the order and the rows without draws."""
    specs = [SensorSpec(signal="Q", noise_sigma=0.1), SensorSpec(signal="U", bias=0.2),
             SensorSpec(signal="Q", noise_sigma=0.3, after_s=1.0), SensorSpec(signal="W", noise_sigma=0.2)]
    fresh = SensorStage(specs, 0.01, 5).tables(50)
    for i, (c, j) in {0: (0, 0), 2: (0, 1), 3: (2, 0)}.items():  # entry -> (channel, row)
        draws = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(1, i))).standard_normal(51)
        np.testing.assert_array_equal(fresh.draws[c, j], draws)
    np.testing.assert_array_equal(fresh.draws[1], 0.0)  # U: a bias, no noise
    plant = AnalyticPlant(load_aircraft("cessna182"))
    layer = Layer(sensors=specs, seed=5)
    layer.start(plant, 0.01)
    trim = plant.trim(168.9, 1000.0)
    obs = plant.reset(trim, trim.state)
    layer.sense(0.0, obs)
    started = layer.sensor_tables(0.01, 50)
    for a, b in zip((started.channels, started.entries, started.draws), (fresh.channels, fresh.entries, fresh.draws)):
        np.testing.assert_array_equal(a, b)
    assert started.names == fresh.names
    with pytest.raises(RuntimeError, match="tables"):
        layer.sense(0.01, obs)  # its generators are the loop's now
    layer.start(plant, 0.01)  # the next controller of the scenario
    layer.sense(0.0, obs)
    assert layer.sensor_tables(0.01, 50) is started
    layer.start(plant, 0.01)  # the next, on the Python loop: its first draws from the tables, then its generators'
    alone = SensorStage(specs, 0.01, 5)
    for t in (0.0, 0.01, 1.0, 1.01):
        layer.sense(t, obs)
        alone.sense(t, obs)
        assert layer.record(plant) == alone.record()
    np.testing.assert_array_equal(layer.sensor_tables(0.01, 60).draws[:, :, :51], fresh.draws)  # another n: rebuilt


# -- atmosphere --------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("intensity", ["light", "moderate", "severe"])
@pytest.mark.parametrize("altitude_ft", [1000.0, 5000.0])
def test_dryden_sigma_and_spectrum(intensity, altitude_ft):
    """sigma within 8% and the Welch PSD within 20% (band averages) of MIL-F-8785C, 100 000 samples at 0.1 s."""
    from scipy.signal import welch

    V, dt, n = 168.9, 0.1, 100_000
    su, sw, Lu, Lw = dryden_parameters(intensity, altitude_ft)
    gen = DrydenGenerator(su, sw, Lu, Lw, V, dt, np.random.default_rng(7))
    x = np.array([gen.sample() for _ in range(n)])
    for i, (sigma, L, comp) in enumerate(((su, Lu, "u"), (sw, Lw, "w"))):
        assert np.std(x[:, i]) == pytest.approx(sigma, rel=0.08)
        f, p = welch(x[:, i], fs=1 / dt, nperseg=4096)
        omega, phi = 2 * np.pi * f, p / (2 * np.pi)  # one-sided, per rad/s
        for lo, hi in ((0.005, 0.02), (0.02, 0.08), (0.08, 0.3), (0.3, 1.0)):  # Hz bands below aliasing
            band = (f >= lo) & (f < hi)
            ratio = phi[band].mean() / dryden_psd(omega[band], sigma, L, V, comp).mean()
            assert ratio == pytest.approx(1.0, abs=0.2), (comp, lo, hi)


def test_mil_spec_parameters():
    su, sw, Lu, Lw = dryden_parameters("moderate", 1000.0)
    assert (Lu, Lw) == pytest.approx((1000.0, 1000.0)) and sw == pytest.approx(0.1 * 30 * 1.6878, rel=1e-4)
    su, sw, Lu, Lw = dryden_parameters("light", 500.0)
    assert Lw == 500.0 and Lu == pytest.approx(500 / (0.177 + 0.000823 * 500) ** 1.2) and su > sw
    assert dryden_parameters("severe", 5000.0)[2:] == (1750.0, 1750.0)


def test_wind_gust_and_turbulence_reach_the_aerodynamics():
    calm = _run(commands=[])
    wind = _run(commands=[], atmosphere={"wind": {"headwind_fps": 10.0},
                                          "gusts": [{"time_s": 1.0, "length_s": 2.0, "w_fps": 8.0}]})
    w = wind.channels["wind_w_fps"]
    t = wind.t
    # gust peak (1-cos, 8 ft/s at mid-gust) on top of the steady wind's body-z part
    peak = w[np.argmin(np.abs(t - 2.01))] - w[np.argmin(np.abs(t - 0.5))]
    assert peak == pytest.approx(8.0, abs=0.3)
    assert np.max(np.abs(wind.channels["W_fps"] - calm.channels["W_fps"])) > 1.0
    turb = _run(commands=[], atmosphere={"turbulence": {"intensity": "light"}})
    assert np.std(turb.channels["wind_u_fps"]) > 0.1
    again, other = _run(commands=[], atmosphere={"turbulence": {"intensity": "light"}}), \
        _run(commands=[], atmosphere={"turbulence": {"intensity": "light"}}, seed=3)
    np.testing.assert_array_equal(turb.channels["U_fps"], again.channels["U_fps"])
    assert not np.array_equal(turb.channels["U_fps"], other.channels["U_fps"])
    with pytest.raises(ScenarioError, match="turbulence"):
        parse_scenario({**BASE, "atmosphere": {"turbulence": {"intensity": "light", "sigma_u_fps": 3}}})


# -- JSBSim --------------------------------------------------------------------------------------
@pytest.mark.jsbsim
@pytest.mark.slow
@pytest.mark.parametrize("kind", FAILURE_KINDS)
def test_jsbsim_every_failure_kind_flies(kind):
    run = _run("jsbsim", failures=[_entry(kind)], duration_s=2.0)
    assert run.status == "ok", run.reason


@pytest.mark.slow
@pytest.mark.jsbsim
def test_jsbsim_layer_acts_as_declared_and_is_seeded():
    layer = dict(failures=[_entry("elevator_stuck", 2.0), _entry("engine_out", 3.0)],
                 sensors=[{"signal": "Q", "bias": 0.4}],
                 atmosphere={"wind": {"headwind_fps": 8.0}, "gusts": [{"time_s": 0.5, "length_s": 1.0, "w_fps": 5.0}],
                             "turbulence": {"intensity": "light"}}, duration_s=4.0)
    a, b, c = _run("jsbsim", **layer), _run("jsbsim", **layer), _run("jsbsim", **layer, seed=5)
    assert a.status == "ok", a.reason
    ch, t = a.channels, a.t
    assert np.ptp(ch["elevator_deg"][t >= 2.0 - 1e-9]) < 1e-9
    assert np.all(np.abs(ch["thrust_lbf"][t > 3.0 + 1e-9]) < 1e-9)
    np.testing.assert_allclose(ch["Q_sensed_dps"] - ch["Q_dps"], 0.4, atol=1e-12)
    assert np.max(ch["wind_w_fps"]) > 2.0  # the gust (plus turbulence) in JSBSim's own wind
    for key in ch:
        np.testing.assert_array_equal(ch[key], b.channels[key])
    assert not np.array_equal(ch["wind_u_fps"], c.channels["wind_u_fps"])


@pytest.mark.jsbsim
@pytest.mark.slow
@pytest.mark.parametrize("intensity", ["light", "moderate", "severe"])
def test_jsbsim_turbulence_sigma_within_its_model(intensity):
    """JSBSim's Tustin Dryden (FGWinds) takes sigma and L from MIL-F-8785C at the aircraft's current
    altitude, which is free on JSBSim (the controllers hold U and theta, not height): the body wind
    divided by the sigma at each sample's altitude has a standard deviation within 20% of 1 over
    150 s (about 25 correlation times; measured 0.92-1.08)."""
    run = _run("jsbsim", commands=[], duration_s=150.0, atmosphere={"turbulence": {"intensity": intensity}})
    assert run.status == "ok", run.reason
    par = np.array([dryden_parameters(intensity, h) for h in run.channels["plant_altitude_ft"]])
    assert np.std(run.channels["wind_u_fps"] / par[:, 0]) == pytest.approx(1.0, abs=0.2)
    assert np.std(run.channels["wind_w_fps"] / par[:, 1]) == pytest.approx(1.0, abs=0.2)


@pytest.mark.slow
def test_results_with_plots_for_a_failure_without_a_factor(tmp_path):
    """The plots label each failure; a kind without a factor (elevator_stuck) is labelled by its kind
    (it used to raise AttributeError and leave no results)."""
    from harness.report.results import write_results
    from harness.run import run_scenario
    from harness.scenario import parse_scenario

    sc = parse_scenario({"name": "stuck", "aircraft": "cessna182", "duration_s": 1.0, "controllers": ["ndi"],
                         "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000.0},
                         "failures": [{"kind": "elevator_stuck", "after_s": 0.5}]})
    out = write_results(run_scenario(sc), tmp_path / "out")
    assert (out / "response.png").is_file() and (out / "summary.json").is_file()


def test_failure_schedule_names_the_steps_it_changes_at():
    """FailureSchedule.next_due_step, the one failure timing of every loop: the step of the next onset, every
    step while a due failure changes with time, past the end once nothing more falls due."""
    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.failures import ThrustScale

    t = np.arange(11) * 0.1
    onset = FailureSchedule([ThrustScale(kind="thrust_scale", factor=0.5, after_s=0.3)], load_aircraft("cessna182"))
    assert onset.next_due_step(t, 1) == 3
    assert onset.update(float(t[3]))[0] is not None
    assert onset.next_due_step(t, 4) == len(t)
    ramp = FailureSchedule([ThrustRamp(kind="thrust_ramp", factor=0.5, duration_s=0.2, after_s=0.6)],
                           load_aircraft("cessna182"))
    assert ramp.next_due_step(t, 0) == 6
    ramp.update(float(t[6]))
    assert [ramp.next_due_step(t, k) for k in (7, 8)] == [7, 8]
