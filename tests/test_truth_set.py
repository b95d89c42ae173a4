"""A labelled truth set for the judge: runs whose truth is known by construction, each asserting the verdict
and, for a planted defect, that the criterion meant to catch it is among those that fail (the right detector
caught it, not a bystander). docs/verdicts.md ("How the verdicts were checked") lists the cases with the
values measured.

Planted (truth) -> expected verdict, the criterion that must catch it:

- NDI with the paper's Fig. 7 gains (0.13/5/8), pitch_step_bad_gains.yaml flown 40 s -> fail,
  limit_cycle_theta_pp_deg.
- A 0.3 deg amplitude, 1.5 s sinusoid on theta (Q its derivative) over a clean run's final window (synthetic)
  -> fail, limit_cycle_theta_pp_deg and final_swing_theta_deg.
- The controllers' Cm_alpha at 50 % (cm_alpha_error.yaml, ndi, no corrector) -> fail,
  steady_state_error_theta_deg; the same in light Dryden turbulence (40 s, seed 0) -> fail,
  tracking_offset_theta_deg.
- The engine at 45 % under engine_fail.yaml's +16.8 ft/s command, ndi+abc -> fail,
  thrust_limited_final_fraction (at the shipped 66 %: pass).
- The elevator at 3 % effectiveness under a +3 deg pitch step, ndi+abc -> fail, elevator_limited_final_fraction
  (at 10 %: pass).
- A 1-cosine gust ending 3 s before the end of a 20 s run -> undetermined (no final window,
  duration_for_final_window_s 32); flown 32 s -> pass.
- ndi and snac_ndi+abc holding trim in light turbulence, 40 s, seeds 0-2 -> pass, the turbulence criteria
  judged and met.
- A 5 deg Gaussian bump (sigma 1 s) on theta, Q its derivative, at 33 s in a clean run's final window
  (synthetic) -> fail, final_swing_theta_deg, while limit_cycle_theta_pp_deg reads 0. Centred (35 s) it fails
  on final_swing_theta_deg too, but the detector then reads a 3.5 deg limit cycle (xfail: a finding).
- pitch_doublet.yaml (as shipped, 50 s) and velocity_step.yaml with ndi -> pass.
- A 3 Hz square wave of 0.3 deg amplitude on the elevator command for 8 s mid-run (synthetic) -> fail,
  elevator_chatter_s about 8 s, the only failing criterion; white noise of 0.05 deg sigma on the command over
  the whole run -> pass, elevator_chatter_s under 1 s.

A synthetic case starts from a clean flown run (velocity_step.yaml, ndi: it passes) and changes only the named
channels, then judges the copy as :func:`harness.run.judge_run` judges a flown run.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from aircraft_models.aircraft import load_aircraft
from harness.judge.verdicts import FINAL_WINDOW, failing
from harness.plants import model_aircraft
from harness.run import criteria_for, judge_run, run_scenario
from harness.scenario import parse_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
LIGHT = {"turbulence": {"model": "dryden", "intensity": "light"}}
HOLD_TRIM = {"name": "hold_trim", "aircraft": "cessna182", "plant": "analytic",
             "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000}, "dt_s": 0.01,
             "gains": {"ku": 0.2, "kq": 1.0, "ktheta": 2.0}}


def shipped(name: str, **changes):
    """A shipped scenario with ``changes`` (its paper figures, which name its own controllers, dropped)."""
    raw = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
    for key in ("paper_jperf", "paper_notes"):
        raw.pop(key, None)
    return parse_scenario({**raw, **changes})


def fly(sc):
    """Every run of ``sc`` by controller, flown and judged."""
    out = run_scenario(sc)
    return {r.controller: r for r in out.runs}


def why(run) -> str:
    return f"{run.verdict}: {failing(run.criteria)} {run.verdict_reason}"


def rejudge(base, **channels):
    """A copy of the clean run with ``channels`` replaced, judged as run_scenario judges a run."""
    sc, run, trim = base
    criteria = criteria_for(sc)
    copy = dataclasses.replace(run, channels={**run.channels, **channels}, metrics={}, criteria={}, verdict="",
                               verdict_reason="")
    judge_run(copy, sc, criteria, load_aircraft(model_aircraft(sc, sc.plant)), trim)
    return copy


# ---------------------------------------------------------------------------------------------- flown runs

@pytest.fixture(scope="module")
def clean():
    """The clean base: velocity_step.yaml with ndi (40 s): (scenario, run, the plant's trim)."""
    sc = shipped("velocity_step", controllers=["ndi"])
    out = run_scenario(sc)
    return sc, out.runs[0], out.plant_trim


@pytest.fixture(scope="module")
def bad_gains():
    return fly(shipped("pitch_step_bad_gains", controllers=["ndi"], duration_s=40.0))["ndi"]


@pytest.fixture(scope="module")
def cm_alpha():
    return fly(shipped("cm_alpha_error", controllers=["ndi"]))["ndi"]


@pytest.fixture(scope="module")
def cm_alpha_turbulent():
    return fly(shipped("cm_alpha_error", controllers=["ndi"], duration_s=40.0, seed=0, atmosphere=LIGHT))["ndi"]


@pytest.fixture(scope="module")
def engine():
    """engine_fail.yaml with ndi+abc: the engine at 45 % (planted) and at the shipped 66 %."""
    runs = {}
    for factor in (0.45, 0.66):
        sc = shipped("engine_fail", controllers=["ndi+abc"],
                     failures=[{"kind": "thrust_scale", "factor": factor, "after_s": 5.0}])
        runs[factor] = fly(sc)["ndi+abc"]
    return runs


@pytest.fixture(scope="module")
def weak_elevator():
    """A +3 deg pitch step with the elevator at 3 % (planted: the surface it needs is beyond its 25 deg stop)
    and at 10 % (within travel) of its effectiveness from 3 s, ndi+abc, 40 s."""
    runs = {}
    for factor in (0.03, 0.1):
        sc = parse_scenario({**HOLD_TRIM, "duration_s": 40.0, "controllers": ["ndi+abc"],
                             "commands": [{"channel": "theta", "time_s": 1.0, "size": 3.0}],
                             "adaptation": {"learning_rate_velocity": 0.01, "learning_rate_pitch": 0.13,
                                            "sigma": 1.0e-4},
                             "failures": [{"kind": "elevator_scale", "factor": factor, "after_s": 3.0}]})
        runs[factor] = fly(sc)["ndi+abc"]
    return runs


def late_gust(duration_s: float):
    """Holding trim with a 10 ft/s vertical 1-cosine gust from 15 s to 17 s."""
    return parse_scenario({**HOLD_TRIM, "duration_s": duration_s, "controllers": ["ndi"],
                           "atmosphere": {"gusts": [{"time_s": 15.0, "length_s": 2.0, "w_fps": 10.0}]}})


@pytest.fixture(scope="module")
def light_turbulence():
    """ndi and snac_ndi+abc holding trim in light Dryden turbulence, 40 s, seeds 0-2: {(seed, controller): run}."""
    runs = {}
    for seed in range(3):
        sc = parse_scenario({**HOLD_TRIM, "duration_s": 40.0, "seed": seed, "controllers": ["ndi", "snac_ndi+abc"],
                             "atmosphere": LIGHT})
        runs.update({(seed, k): r for k, r in fly(sc).items()})
    return runs


# -------------------------------------------------------------------------------------- planted limit cycles

def test_fig7_gains_limit_cycle_fails_on_the_limit_cycle(bad_gains):
    """NDI with the paper's Fig. 7 gains limit-cycles behind the rate limiter (theta 0.17 deg peak to peak,
    scenarios/pitch_step_bad_gains.yaml): caught by the limit-cycle detector, 0.17 within 0.03."""
    run = bad_gains
    assert run.status == "ok" and run.verdict == "fail", why(run)
    assert "limit_cycle_theta_pp_deg" in failing(run.criteria), why(run)
    assert run.metrics["limit_cycle_theta_pp_deg"] == pytest.approx(0.17, abs=0.03)
    assert run.verdict_reason.startswith("limit_cycle_theta_pp_deg")


def test_synthetic_sinusoid_in_the_final_window_fails(clean):
    """0.3 deg amplitude at a 1.5 s period on theta from the final window's start (30 s), Q = dtheta/dt: a 0.6
    deg peak-to-peak limit cycle (detector within 5 %) and a 0.6 deg final swing (within 5 %), both failing."""
    base = clean[1]
    t = base.t
    on = t >= 30.0
    w = 2 * math.pi / 1.5
    d_theta = np.where(on, 0.3 * np.sin(w * (t - 30.0)), 0.0)
    d_q = np.where(on, 0.3 * w * np.cos(w * (t - 30.0)), 0.0)
    run = rejudge(clean, theta_deg=base.channels["theta_deg"] + d_theta, Q_dps=base.channels["Q_dps"] + d_q)
    assert run.verdict == "fail", why(run)
    bad = failing(run.criteria)
    assert {"limit_cycle_theta_pp_deg", "final_swing_theta_deg"} <= set(bad), why(run)
    assert run.metrics["limit_cycle_theta_pp_deg"] == pytest.approx(0.6, rel=0.05)
    assert run.metrics["final_swing_theta_deg"] == pytest.approx(0.6, rel=0.05)


# ------------------------------------------------------------------------------------------ planted offsets

def test_cm_alpha_error_offset_fails_on_steady_state_error(cm_alpha):
    """The controllers' model with Cm_alpha at 50 %, no corrector: a pitch offset of several degrees."""
    run = cm_alpha
    assert run.verdict == "fail", why(run)
    assert "steady_state_error_theta_deg" in failing(run.criteria), why(run)
    assert run.metrics["steady_state_error_theta_deg"] > 1.0
    assert run.verdict_reason.startswith("steady_state_error_theta_deg")


def test_cm_alpha_error_offset_in_turbulence_fails_on_tracking_offset(cm_alpha_turbulent):
    """The same planted offset in light turbulence: the calm-air steady-state error is not judged there, the
    offset beyond three standard errors is, and catches it."""
    run = cm_alpha_turbulent
    assert run.verdict == "fail", why(run)
    assert "tracking_offset_theta_deg" in failing(run.criteria), why(run)
    assert run.criteria["steady_state_error_theta_deg"]["passed"] is None  # calm-air: not judged
    assert run.metrics["tracking_offset_theta_deg"] > 1.0


# --------------------------------------------------------------------------------------- planted saturation

def test_engine_too_weak_for_the_climb_fails_on_thrust_limit(engine):
    """At 45 % thrust the commanded +16.8 ft/s needs more than the engine gives: the throttle sits at its ceiling
    over the final window (fraction above 0.9). At the shipped 66 % ndi+abc holds it and passes."""
    run = engine[0.45]
    assert run.verdict == "fail", why(run)
    assert "thrust_limited_final_fraction" in failing(run.criteria), why(run)
    assert run.metrics["thrust_limited_final_fraction"] > 0.9
    healthy = engine[0.66]
    assert healthy.verdict == "pass", why(healthy)
    assert healthy.metrics["thrust_limited_final_fraction"] == 0.0


def test_elevator_too_weak_for_the_step_fails_on_elevator_limit(weak_elevator):
    """At 3 % effectiveness the +3 deg step needs more than the 25 deg stop: the surface sits on it over the final
    window (fraction above 0.9). At 10 % the corrector finds the surface within travel and the run passes."""
    run = weak_elevator[0.03]
    assert run.verdict == "fail", why(run)
    assert "elevator_limited_final_fraction" in failing(run.criteria), why(run)
    assert run.metrics["elevator_limited_final_fraction"] > 0.9
    within = weak_elevator[0.1]
    assert within.verdict == "pass", why(within)
    assert within.metrics["elevator_limited_final_fraction"] == 0.0


# ------------------------------------------------------------------------------------ a gust before the end

def test_gust_just_before_the_end_is_undetermined_then_judged():
    """A gust ending 3 s before the end leaves no final window: undetermined, not pass or fail, and the criteria
    entry says the duration that gives one (17 s + 10 s settle + 5 s window = 32 s). Flown that long, the run
    has a final window and, the gust long gone in calm air, passes."""
    (run,) = fly(late_gust(20.0)).values()
    assert run.status == "ok" and run.verdict == "undetermined", why(run)
    assert "final window" in run.verdict_reason
    entry = run.criteria[FINAL_WINDOW]
    assert entry["undetermined"] is True and entry["passed"] is None
    assert entry["duration_for_final_window_s"] == pytest.approx(32.0, abs=1e-6)
    (longer,) = fly(late_gust(entry["duration_for_final_window_s"])).values()
    assert FINAL_WINDOW not in longer.criteria
    assert longer.metrics["final_window_start_s"] == pytest.approx(27.0, abs=1e-6)
    assert longer.verdict == "pass", why(longer)


# ---------------------------------------------------------------------------- light turbulence, good tracking

@pytest.mark.parametrize("controller", ["ndi", "snac_ndi+abc"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_light_turbulence_with_good_tracking_passes(light_turbulence, seed, controller):
    """Holding trim in light turbulence: a pass, with the turbulence criteria judged (and met), not skipped."""
    run = light_turbulence[(seed, controller)]
    assert run.verdict == "pass", why(run)
    for name in ("tracking_offset_theta_deg", "tracking_offset_U_fps", "gust_rms_theta_ratio_nd",
                 "gust_rms_U_ratio_nd"):
        assert run.criteria[name]["passed"] is True, (name, run.criteria.get(name))


# ------------------------------------------------------------------------------ a large non-periodic swing

def bumped(clean, centre_s: float):
    """The clean run with a 5 deg Gaussian bump (sigma 1 s) on theta at ``centre_s``, Q = dtheta/dt, judged."""
    base = clean[1]
    t = base.t
    bump = 5.0 * np.exp(-0.5 * (t - centre_s) ** 2)
    return rejudge(clean, theta_deg=base.channels["theta_deg"] + bump,
                   Q_dps=base.channels["Q_dps"] - (t - centre_s) * bump)


def test_large_non_periodic_swing_fails_on_final_swing(clean):
    """A single 5 deg Gaussian bump (sigma 1 s) at 33 s in the final window (30-40 s): no limit cycle (the
    detector reads 0), and the final swing catches it: the peak to peak of the bump about its least-squares line
    over the window (numpy's polyfit, 5.85 deg), within 0.01 deg (the clean run's own swing is 0.0006 deg)."""
    run = bumped(clean, 33.0)
    assert run.metrics["limit_cycle_theta_pp_deg"] == 0.0
    assert run.verdict == "fail", why(run)
    assert "final_swing_theta_deg" in failing(run.criteria), why(run)
    t = clean[1].t
    w = t >= 30.0 - 1e-9
    bump = 5.0 * np.exp(-0.5 * (t[w] - 33.0) ** 2)
    residual = bump - np.polyval(np.polyfit(t[w], bump, 1), t[w])
    assert run.metrics["final_swing_theta_deg"] == pytest.approx(np.ptp(residual), abs=0.01)
    assert run.metrics["final_window_start_s"] == pytest.approx(30.0)


def test_centred_non_periodic_swing_fails_on_final_swing(clean):
    """The same bump centred in the final window (35 s): the final swing is the bump's 5 deg (within 2 %; the
    window's line is flat by symmetry) and fails."""
    run = bumped(clean, 35.0)
    assert run.verdict == "fail", why(run)
    assert "final_swing_theta_deg" in failing(run.criteria), why(run)
    assert run.metrics["final_swing_theta_deg"] == pytest.approx(5.0, rel=0.02)


@pytest.mark.xfail(strict=True, reason="finding: the limit-cycle detector takes a single 5 deg Gaussian bump "
                   "(sigma 1 s) centred in the 10 s final window for a sustained limit cycle, "
                   "limit_cycle_theta_pp_deg 3.50 (period 5.0 s, the longest it tries: 4 crossings, persistence "
                   "1.01, explained 0.98); off centre (33 s) it reads 0. The verdict is still fail, but its "
                   "reason names a limit cycle that is not there")
def test_centred_non_periodic_swing_is_no_limit_cycle(clean):
    """Truth: one excursion is not a periodic oscillation, wherever it sits in the window."""
    run = bumped(clean, 35.0)
    assert run.metrics["limit_cycle_theta_pp_deg"] == 0.0, run.metrics["limit_cycle_theta_pp_deg"]


# -------------------------------------------------------------------------------------------- clean runs pass

def test_clean_pitch_doublet_passes():
    """scenarios/pitch_doublet.yaml as shipped (50 s) with ndi."""
    run = fly(shipped("pitch_doublet", controllers=["ndi"]))["ndi"]
    assert run.verdict == "pass", why(run)
    assert "final_window_start_s" in run.metrics


def test_clean_velocity_step_passes(clean):
    run = clean[1]
    assert run.verdict == "pass", why(run)
    assert run.metrics["elevator_chatter_s"] == 0.0


# ------------------------------------------------------------------------------------------- surface chatter

def test_chattering_elevator_fails_on_chatter_alone(clean):
    """A 3 Hz square wave of 0.3 deg amplitude on the elevator command from 16 s to 24 s (before the final
    window): 8 s of chatter, less at most two half periods (1/3 s: the time counted runs from the first turning
    point to the last, so the first half cycle is outside it, and on the run's own slowly moving command each
    extreme may sit anywhere on its 0.07 s plateau after the 0.1 s average; measured 7.77 s), and the only
    failing criterion."""
    base = clean[1]
    t = base.t
    on = (t >= 16.0) & (t < 24.0)
    square = np.where(on, 0.3 * np.sign(np.sin(2 * math.pi * 3.0 * (t - 16.0) + 1e-9)), 0.0)
    run = rejudge(clean, elevator_cmd_deg=base.channels["elevator_cmd_deg"] + square)
    assert 8.0 - 2.0 / 6.0 <= run.metrics["elevator_chatter_s"] <= 8.0
    assert run.verdict == "fail", why(run)
    assert failing(run.criteria) == ["elevator_chatter_s"], why(run)


def test_noise_on_the_elevator_command_is_not_chatter(clean):
    """White noise of 0.05 deg sigma on the elevator command over the whole run: under 1 s of chatter; a pass."""
    base = clean[1]
    noise = 0.05 * np.random.default_rng(3).standard_normal(len(base.t))
    run = rejudge(clean, elevator_cmd_deg=base.channels["elevator_cmd_deg"] + noise)
    assert run.metrics["elevator_chatter_s"] < 1.0
    assert run.criteria["elevator_chatter_s"]["passed"] is True
    assert run.verdict == "pass", why(run)


# ------------------------------------------------------------------------------ issue 20's two cases, as filed

DATA = Path(__file__).parent / "data"


def test_doublet_with_gusts_ending_late_passes_no_run():
    """Issue 20, case 1 (tests/data/issue20_doublet_gusts.yaml, 36 s): the last gust ends at 22 s, so no final
    window; every run is undetermined (ndi+abc_desired holds a 1.7 deg limit cycle that a pass would hide), and
    at 50 s ndi+abc_desired fails on it."""
    from harness.scenario import load_scenario

    sc = load_scenario(DATA / "issue20_doublet_gusts.yaml")
    runs = fly(sc)
    assert {r.verdict for r in runs.values()} == {"undetermined"}, {k: why(r) for k, r in runs.items()}
    assert runs["ndi"].criteria[FINAL_WINDOW]["duration_for_final_window_s"] == pytest.approx(37.0)
    longer = fly(sc.model_copy(update={"duration_s": 50.0, "controllers": ["ndi", "ndi+abc_desired"]}))
    assert longer["ndi"].verdict == "pass", why(longer["ndi"])
    assert "limit_cycle_theta_pp_deg" in failing(longer["ndi+abc_desired"].criteria)
    assert longer["ndi+abc_desired"].metrics["limit_cycle_theta_pp_deg"] > 1.0


def _severe_engine(plant: str):
    from harness.scenario import load_scenario

    return {r.controller: r for r in run_scenario(load_scenario(DATA / "issue20_severe_engine.yaml"), plant).runs}


def test_severe_turbulence_engine_failure_passes_no_run_analytic():
    """Issue 20, case 2 (severe Dryden turbulence, the engine at 50 % from 5 s, +2 deg pitch step): the runs
    that end 7-10 ft/s slow fail on the airspeed offset beyond the gusts or on the thrust at its ceiling."""
    runs = _severe_engine("analytic")
    assert set(runs) == {"ndi", "ndi+abc", "snac_ndi", "snac_ndi+abc"}
    for r in runs.values():
        assert r.verdict == "fail", why(r)
        assert {"tracking_offset_U_fps", "thrust_limited_final_fraction"} & set(failing(r.criteria)), why(r)
    for name in ("ndi+abc", "snac_ndi+abc"):  # the adaptive ones hold the speed only at full throttle
        assert runs[name].metrics["thrust_limited_final_fraction"] > 0.5


@pytest.mark.slow
@pytest.mark.jsbsim
def test_severe_turbulence_engine_failure_passes_no_run_jsbsim():
    """The same on JSBSim: ndi and snac_ndi sit below their pitch command (tracking_offset_theta_deg), the
    adaptive ones at the engine's ceiling."""
    runs = _severe_engine("jsbsim")
    for r in runs.values():
        assert r.verdict == "fail", why(r)
    for name in ("ndi", "snac_ndi"):
        assert runs[name].metrics["tracking_offset_theta_deg"] > 0.5, why(runs[name])


def test_a_command_without_a_steady_state_is_flown_and_reported():
    """A transient 9 deg pitch command at the trim airspeed (tests/data/pitch_pulse_9deg.yaml) has no steady
    state: the climb needs 632 lbf of a 500 lbf engine. Every controller flies it to the end (SNAC-NDI's
    reference model takes the nearest steady point, the farthest one along the line from the trim), and the
    verdict reports it without judging it."""
    from harness.scenario import load_scenario

    runs = fly(load_scenario(DATA / "pitch_pulse_9deg.yaml"))
    for r in runs.values():
        assert r.status == "ok", r.reason
        assert r.t_end == pytest.approx(30.0)
        note = r.criteria["commands"]["note"]
        assert "from 2 s" in note and "no steady state" in note and r.criteria["commands"]["passed"] is None
        assert "commands:" in r.verdict_reason
    fraction = float(runs["snac_ndi"].criteria["commands"]["note"].split("the nearest is ")[1].split(" ")[0])
    assert 0.5 < fraction < 0.9  # measured 0.68
