"""Verdicts under disturbances and on short runs, and what the controllers sense in wind.

| test | what it shows |
|---|---|
| short_run_settling_is_undetermined | a step watched less than its settling limit is not failed; longer, it is |
| a_short_run_of_a_step_is_not_failed | the same through run_scenario (0.5 s of the velocity step) |
| step_metrics_with_sensor_noise | settling and overshoot of a first-order step with white noise well inside the band |
| band_cannot_hold_a_disturbance_larger_than_it | why turbulence leaves the 5 % band undefined (never settles) |
| calm_air_criteria_not_judged_in_turbulence | with continuous turbulence they are shown, with the reason, not judged |
| weights_bounded_means_bounded | gust-following weights pass; a drift or a weight on its clip fails |
| gusts_are_final_window_events | a gust's end starts the settle time like a command |
| air_data_* | in wind the controllers sense U, W air-relative (both plants); a steady wind is then invisible |
"""
import math

import numpy as np
import pytest

from aircraft_models.states import Controls, LongitudinalState, Observation
from harness.judge.metrics import final_window, internals_metrics, step_response
from harness.judge.verdicts import judge, scenario_criteria
from harness.loop.sensors import air_data
from harness.run import run_scenario
from harness.scenario import parse_scenario

DT = 0.01
BASE = {"name": "d", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
        "duration_s": 25.0, "controllers": ["ndi"], "commands": [{"channel": "theta", "time_s": 0.5, "size": 2.0}]}


def _t(duration):
    return np.arange(round(duration / DT) + 1) * DT


def test_short_run_settling_is_undetermined():
    cs = scenario_criteria()
    short, _ = judge("ok", {"settling_time_U_s": math.nan, "settling_observed_U_s": 0.4}, cs)
    assert short["settling_time_U_s"]["passed"] is None and "undetermined" in short["settling_time_U_s"]["note"]
    long_, verdict = judge("ok", {"settling_time_U_s": math.nan, "settling_observed_U_s": 35.0}, cs)
    assert long_["settling_time_U_s"]["passed"] is False and verdict == "fail"
    settled, _ = judge("ok", {"settling_time_U_s": 12.0}, cs)
    assert settled["settling_time_U_s"]["passed"] is True


def test_a_short_run_of_a_step_is_not_failed():
    sc = parse_scenario({**BASE, "duration_s": 0.5, "commands": [{"channel": "U", "time_s": 0.1, "size": 10.0}]})
    (run,) = run_scenario(sc).runs
    assert run.metrics["settling_observed_U_s"] == pytest.approx(0.4)
    assert run.criteria["settling_time_U_s"]["passed"] is None
    assert run.verdict == "undetermined", run.criteria  # not failed, and not passed without a judgement


def test_step_metrics_with_sensor_noise():
    """A first-order step (tau 2 s) with white noise of 0.5 % of the step, inside the 5 % band: the
    settling time is within 0.5 s of tau ln 20 and the overshoot is the noise's peak (< 2 %)."""
    tau, t = 2.0, _t(40.0)
    rng = np.random.default_rng(4)
    y = 1.0 - np.exp(-t / tau) + 0.005 * rng.standard_normal(len(t))
    r = step_response(t, y, 0.0, 0.0, 1.0, band=0.05)
    assert r.settling_time_s == pytest.approx(tau * math.log(20.0), abs=0.5)
    assert r.overshoot_pct < 2.0
    assert r.steady_state_error < 0.005


def test_band_cannot_hold_a_disturbance_larger_than_it():
    """A disturbance of the size light turbulence gives (a 4 s response of 3 % of the step, the
    measured theta response in campaigns/nominal_base.yaml is 0.07-0.13 deg on 2 deg) with a 5 % band
    keeps leaving the band to the end: it "settles" only by a last re-entry late in the run (after the
    30 s limit) or never, whatever the controller."""
    t = _t(40.0)
    rng = np.random.default_rng(5)
    w = np.convolve(rng.standard_normal(len(t)), np.ones(400) / 20.0, mode="same")  # low-pass, ~4 s
    y = 1.0 - np.exp(-t / 2.0) + 0.03 * w / np.std(w)
    ts = step_response(t, y, 0.0, 0.0, 1.0, band=0.05).settling_time_s
    assert math.isnan(ts) or ts > 30.0


def test_calm_air_criteria_not_judged_in_turbulence():
    m = {"settling_time_theta_s": math.nan, "settling_observed_theta_s": 35.0, "overshoot_theta_pct": 50.0,
         "limit_cycle_nz_pp_g": 0.13, "steady_state_error_U_fps": 2.0, "max_load_factor_g": 5.0}
    entries, verdict = judge("ok", m, scenario_criteria(continuous_turbulence=True))
    for name in ("settling_time_theta_s", "overshoot_theta_pct", "limit_cycle_nz_pp_g", "steady_state_error_U_fps"):
        assert entries[name]["passed"] is None and "continuous turbulence" in entries[name]["note"]
    assert entries["max_load_factor_g"]["passed"] is False and verdict == "fail"  # loads stay judged
    calm, _ = judge("ok", m, scenario_criteria())
    assert calm["overshoot_theta_pct"]["passed"] is False

    class Spec:
        min, max, reason = None, 60.0, "judged here on purpose"

    mine, _ = judge("ok", m, scenario_criteria({"overshoot_theta_pct": Spec()}, continuous_turbulence=True))
    assert mine["overshoot_theta_pct"]["passed"] is True  # a scenario's own criterion is judged


def test_calm_air_criteria_not_judged_in_a_turbulent_scenario_run():
    sc = parse_scenario({**BASE, "duration_s": 2.0, "atmosphere": {"turbulence": {"intensity": "light"}}})
    (run,) = run_scenario(sc).runs
    assert run.criteria["settling_time_theta_s"]["passed"] is None
    assert "continuous turbulence" in run.criteria["settling_time_theta_s"]["note"]


def test_weights_bounded_means_bounded():
    """Limits 20 ft/s^2 and 200 deg/s^2: weights that follow gusts about a steady mean are bounded; a
    steady drift (the last quarter's mean 25 deg/s^2 from the third's) or a weight near its clip is not."""
    t = _t(40.0)
    rng = np.random.default_rng(6)
    gusty = np.convolve(rng.standard_normal(len(t)), np.ones(100) / 10.0, mode="same")  # ~ +-3, moves to the end
    limits = (20.0, 200.0)

    def bounded(wu, wq):
        return internals_metrics({"abc_w_velocity": wu, "abc_w_pitch": wq}, limits)["abc_weights_bounded_bool"]

    growing = np.abs(gusty) * (1 + t / 10)  # late peaks above the early ones: the old test called this unbounded
    assert bounded(0.1 * gusty, growing) == 1.0
    assert bounded(0.1 * gusty, 2.5 * t) == 0.0          # drifts 25 deg/s^2 per 10 s
    assert bounded(0.1 * gusty, 0 * t + 195.0) == 0.0    # held by the clip, not by sigma-modification
    assert bounded(0.1 * gusty, np.where(t > 30, np.nan, 1.0)) == 0.0


def test_gusts_are_final_window_events():
    assert final_window(40.0, 0.0, [5.0]) == (30.0, 40.0)
    assert final_window(40.0, 0.0, [5.0, 22.0 + 3.0]) == (35.0, 40.0)  # a gust at 22 s lasting 3 s
    sc = parse_scenario({**BASE, "duration_s": 30.0,
                         "atmosphere": {"gusts": [{"time_s": 12.0, "length_s": 2.0, "w_fps": 3.0}]}})
    (run,) = run_scenario(sc).runs
    assert run.metrics["final_window_start_s"] == pytest.approx(24.0)


def test_air_data_subtracts_the_body_wind():
    obs = Observation(LongitudinalState(170.0, 5.0, 0.01, 0.03), 0.2, 0.001, Controls(0.02, 200.0))
    assert air_data(obs, (0.0, 0.0)) is obs
    air = air_data(obs, (-3.0, 2.0))
    assert air.state == LongitudinalState(173.0, 3.0, 0.01, 0.03)
    assert (air.Udot, air.Qdot, air.controls) == (obs.Udot, obs.Qdot, obs.controls)  # inertial sensors


def _wind_run(plant, wind):
    extra = {"atmosphere": {"wind": {"vertical_fps": wind}}} if wind else {}
    sc = parse_scenario({**BASE, "plant": plant, "sensors": [{"signal": "U"}, {"signal": "W"}], **extra})
    (run,) = run_scenario(sc).runs
    return run


@pytest.mark.parametrize("plant", ["analytic", pytest.param("jsbsim", marks=[pytest.mark.slow, pytest.mark.jsbsim])])
def test_air_data_makes_a_steady_wind_invisible(plant):
    """In a steady 5 ft/s updraft the controllers sense U, W air-relative (logged sensed = true minus the
    body wind), so NDI tracks its pitch step as in calm air (final theta within 0.1 deg of the calm
    run's, airspeed within 0.1 ft/s); sensing the inertial W it would fly at an angle of attack
    about 1.7 deg off the one its model assumes. (Analytic: 0.000 deg apart. JSBSim: 0.072 deg, its
    steady pitch error under NDI, which has no integrator: the identified model's residual, about 2e-4
    in Cm, gives 0.1-0.2 deg that moves with the operating point, docs/jsbsim.md.)"""
    windy, calm = _wind_run(plant, 5.0), _wind_run(plant, 0.0)
    c = windy.channels
    assert np.nanmax(np.abs(c["wind_w_fps"])) > 4.0
    assert np.allclose(c["W_sensed_fps"][1:], (c["W_fps"] - c["wind_w_fps"])[1:], atol=1e-9)
    assert np.allclose(c["U_sensed_fps"][1:], (c["U_fps"] - c["wind_u_fps"])[1:], atol=1e-9)
    assert windy.status == "ok" and windy.verdict == calm.verdict  # judged as in calm air
    assert [k for k, e in windy.criteria.items() if e["passed"] is False] == \
        [k for k, e in calm.criteria.items() if e["passed"] is False]
    assert c["theta_deg"][-1] == pytest.approx(calm.channels["theta_deg"][-1], abs=0.02 if plant == "analytic" else 0.1)
    air_u = c["U_fps"][-1] - c["wind_u_fps"][-1]
    assert air_u == pytest.approx(calm.channels["U_fps"][-1], abs=0.1)


def test_overshoot_below_the_channel_resolution_is_none():
    """A 0.1 deg step whose peak passes the final value by 0.03 deg (30 %, within the 0.05 deg floor)
    has no overshoot; by 0.08 deg it has 80 %."""
    t = _t(20.0)
    for peak, expected in ((0.03, 0.0), (0.08, 80.0)):
        y = np.minimum(t, 1.0) * 0.1 + peak * np.exp(-((t - 3.0) ** 2))  # ramp to 0.1 by 1 s, a bump at 3 s
        r = step_response(t, y, 0.0, 0.0, 0.1, band=0.05, resolution=0.05)
        assert r.overshoot_pct == pytest.approx(expected, abs=1.0)


def test_a_step_from_an_unsettled_response_has_no_shape():
    """A 2 ft/s step at 1 s while the response still regulates a 4 ft/s initial offset: its rise and
    overshoot are not those of a step (left out); its settling time is measured."""
    from harness.judge.metrics import step_metrics
    from harness.loop.simulate import CHANNELS, RunResult

    t = _t(40.0)
    ref = np.where(t >= 1.0, 171.0, 169.0)
    U = np.where(t >= 1.0, 171.0 + (169.0 + 4.0 * math.exp(-0.2) - 171.0) * np.exp(-(t - 1.0) / 5.0),
                 169.0 + 4.0 * np.exp(-t / 5.0))
    ch = {c: np.zeros(len(t)) for c in CHANNELS}
    ch.update(U_fps=U, U_ref_fps=ref)
    run = RunResult("x", "analytic", t, ch, {}, "ok", t_end=40.0)

    class Off:
        U_fps, theta_deg = 4.0, 0.0

    class Cmd:
        channel, time_s, size = "U", 1.0, 2.0

    m = step_metrics(run, [Cmd()], Off())
    assert "overshoot_U_step2_pct" not in m and "settling_time_U_step2_s" in m
    assert m["settling_time_U_step2_s"] == pytest.approx(5.0 * math.log(1.2757 / 0.5), abs=0.1)


def test_coupling_from_the_other_channel_is_not_overshoot():
    """A 1 deg pitch step at 1 s that has settled when a speed step at 10 s knocks theta 0.5 deg
    above its command: the step's overshoot is 0 (its own response), the excursion delays its settling."""
    from harness.judge.metrics import step_metrics
    from harness.loop.simulate import CHANNELS, RunResult

    t = _t(40.0)
    theta = np.where(t >= 1.0, 1.0 - np.exp(-(t - 1.0) / 1.0), 0.0) + 0.5 * np.where(
        t >= 10.0, (t - 10.0) * np.exp(1 - (t - 10.0)), 0.0)  # a 0.5 deg bump peaking at 11 s
    ch = {c: np.zeros(len(t)) for c in CHANNELS}
    ch.update(theta_deg=theta, theta_ref_deg=np.where(t >= 1.0, 1.0, 0.0), U_fps=169.0 + 0 * t,
              U_ref_fps=np.where(t >= 10.0, 179.0, 169.0))
    run = RunResult("x", "analytic", t, ch, {}, "ok", t_end=40.0)

    class Step:
        def __init__(self, channel, time_s, size):
            self.channel, self.time_s, self.size = channel, time_s, size

    m = step_metrics(run, [Step("theta", 1.0, 1.0), Step("U", 10.0, 10.0)])
    assert m["overshoot_theta_pct"] == 0.0
    assert m["settling_time_theta_s"] > 10.0  # back in the 0.05 deg band only after the bump


def test_tracking_jperf_scores_against_the_command_in_force():
    """Without commands, or with one step at t = 0, it is Eq. (42) itself (one desired point); on a
    doublet it differs from Eq. (42) as the paper scores it (the final command, the trim, from t = 0)."""
    calm = parse_scenario({**BASE, "duration_s": 6.0, "commands": [], "initial_offset": {"theta_deg": 0.5}})
    (run,) = run_scenario(calm).runs
    assert run.metrics["jperf_tracking"] == pytest.approx(run.metrics["jperf"], rel=1e-9)
    step = parse_scenario({**BASE, "duration_s": 6.0, "commands": [{"channel": "theta", "time_s": 0.0, "size": 1.0}]})
    (run,) = run_scenario(step).runs
    assert run.metrics["jperf_tracking"] == pytest.approx(run.metrics["jperf"], rel=1e-6)
    steps = [{"channel": "theta", "time_s": 1.0, "size": 2.0}, {"channel": "theta", "time_s": 6.0, "size": -2.0}]
    doublet = parse_scenario({**BASE, "duration_s": 12.0, "commands": steps})
    (run,) = run_scenario(doublet).runs
    assert abs(run.metrics["jperf_tracking"] / run.metrics["jperf"] - 1.0) > 0.1


def test_a_step_within_the_resolution_has_no_shape():
    """A 0.001 deg pitch command (a dispersed doublet near zero) with a 0.06 deg bump: no overshoot graded."""
    from harness.judge.metrics import step_metrics
    from harness.loop.simulate import CHANNELS, RunResult

    t = _t(30.0)
    ch = {c: np.zeros(len(t)) for c in CHANNELS}
    ch.update(theta_deg=0.06 * np.exp(-((t - 3.0) ** 2)), theta_ref_deg=np.where(t >= 1.0, 0.001, 0.0),
              U_fps=169.0 + 0 * t, U_ref_fps=169.0 + 0 * t)
    run = RunResult("x", "analytic", t, ch, {}, "ok", t_end=30.0)

    class Cmd:
        channel, time_s, size = "theta", 1.0, 0.001

    m = step_metrics(run, [Cmd()])
    assert "overshoot_theta_pct" not in m and m["settling_time_theta_s"] == pytest.approx(3.0, abs=1.0)
