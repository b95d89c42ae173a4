"""Stability margins loop at a time (harness.analysis, issue 21): the margins of transfer functions known in
closed form, the linearised plant against the analytic Jacobian, NDI and SNAC-NDI at the paper's good and
marginal (Fig. 7) gains, the margins in every run's metrics and summary.json, and ``harness margins``."""
from __future__ import annotations

import json
import math
from pathlib import Path

import control
import numpy as np
import pytest

from aircraft_models.actuators import Actuators
from aircraft_models.linearise import analytic_jacobian
from harness.analysis import MARGIN_METRICS, analyse_run
from harness.analysis.linear import SENSED, analytic_plant, controller_gains, linearise_loop
from harness.analysis.margins import LoopMargins, loop_margins
from harness.scenario import load_scenario, parse_scenario

from .conftest import build_controller

s = control.tf("s")


# -- margins of known transfer functions -------------------------------------------------------------
@pytest.mark.parametrize("k", [0.5, 1.0, 2.0, 4.0])
def test_third_order_type_one_loop_has_gain_margin_6_over_k(k):
    """k/(s(s+1)(s+2)): the phase is -180 deg at w = sqrt(2), where |L| = k/6, so GM = 6/k."""
    m = loop_margins(k / (s * (s + 1) * (s + 2)))
    assert m.gain_margin_db == pytest.approx(20 * math.log10(6 / k), abs=1e-6)
    assert m.phase_crossover_rad_s == pytest.approx(math.sqrt(2), rel=1e-6)
    # the gain crossover solves w^2 (w^2 + 1) (w^2 + 4) = k^2; the phase margin is 90 - atan(w) - atan(w/2)
    w = m.gain_crossover_rad_s
    assert w ** 2 * (w ** 2 + 1) * (w ** 2 + 4) == pytest.approx(k ** 2, rel=1e-6)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(math.atan(w) + math.atan(w / 2)), abs=1e-6)
    assert m.delay_margin_s == pytest.approx(math.radians(m.phase_margin_deg) / w)


def test_integrator_has_infinite_gain_margin_and_90_deg_phase_margin():
    m = loop_margins(1 / s)
    assert math.isinf(m.gain_margin_db) and math.isnan(m.phase_crossover_rad_s)
    assert m.phase_margin_deg == pytest.approx(90.0)
    assert m.gain_crossover_rad_s == pytest.approx(1.0)
    assert m.delay_margin_s == pytest.approx(math.pi / 2)
    # (S - T)/2 = (s - 1)/(2 (s + 1)) has magnitude 1/2 everywhere: the disk margin alpha is 2
    assert m.disk_margin_alpha == pytest.approx(2.0, rel=1e-6)
    assert m.disk_phase_margin_deg == pytest.approx(90.0, abs=1e-3)
    d = m.as_dict()
    assert d["gain_margin_db"] is None and d["phase_crossover_rad_s"] is None and d["phase_margin_deg"] == 90.0
    assert set(d) == set(LoopMargins.__dataclass_fields__)


@pytest.mark.parametrize("k, T", [(1.0, 0.2), (2.0, 0.3), (0.5, 1.0)])
def test_delayed_integrator_margins(k, T):
    """k e^{-sT}/s (delay by a 10th-order Pade approximant): crossover k, PM 90 deg - kT rad, delay
    margin pi/(2k) - T, phase crossover pi/(2T) with GM pi/(2kT)."""
    num, den = control.pade(T, 10)
    m = loop_margins(k * control.tf(num, den) / s)
    assert m.gain_crossover_rad_s == pytest.approx(k, rel=1e-6)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(k * T), abs=1e-3)
    assert m.delay_margin_s == pytest.approx(math.pi / (2 * k) - T, abs=1e-4)
    assert m.phase_crossover_rad_s == pytest.approx(math.pi / (2 * T), rel=1e-4)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(math.pi / (2 * k * T)), abs=1e-3)


def test_state_space_and_frequency_response_data_agree():
    L = 2 / (s * (s + 1) * (s + 2))
    tf_m, ss_m = loop_margins(L), loop_margins(control.ss(L))
    frd_m = loop_margins(control.frd(L, np.logspace(-2, 2, 2000)))
    for f in ("gain_margin_db", "phase_margin_deg", "gain_crossover_rad_s", "phase_crossover_rad_s"):
        assert getattr(ss_m, f) == pytest.approx(getattr(tf_m, f), rel=1e-6)
        assert getattr(frd_m, f) == pytest.approx(getattr(tf_m, f), rel=1e-4)
    assert math.isnan(frd_m.disk_margin_alpha)  # python-control's disk_margins takes LTI systems only
    assert ss_m.disk_margin_alpha == pytest.approx(tf_m.disk_margin_alpha)


def test_a_loop_below_unity_gain_has_no_crossover():
    m = loop_margins(0.5 / (s + 1))
    assert math.isinf(m.phase_margin_deg) and math.isinf(m.gain_margin_db) and math.isinf(m.delay_margin_s)
    assert m.as_dict()["phase_margin_deg"] is None


def test_loop_margins_refuses_mimo():
    with pytest.raises(TypeError):
        loop_margins(control.ss(-np.eye(2), np.eye(2), np.eye(2), 0))


# -- the linearised plant ----------------------------------------------------------------------------
def test_analytic_plant_jacobian_matches_the_analytic_one(c182, c182_trim):
    p = analytic_plant(c182, c182_trim)
    ref = analytic_jacobian(c182, c182_trim)
    np.testing.assert_allclose(p.A[:4, :4], ref, rtol=1e-4, atol=1e-7)
    act = Actuators(c182.actuators)
    # Eq. 40: the servo; Eq. 41: the engine lag; the commands act only through them
    assert p.A[4, 5] == pytest.approx(1.0)
    assert p.A[5, 4] == pytest.approx(-act.wn2) and p.B[5, 0] == pytest.approx(act.wn2)
    assert p.A[5, 5] == pytest.approx(-act.two_zeta_wn)
    assert p.A[6, 6] == pytest.approx(-act.inv_tau) and p.B[6, 1] == pytest.approx(act.inv_tau)
    np.testing.assert_allclose(p.B[:4], 0.0, atol=1e-9)
    assert p.A[2, 4] < 0 or p.A[2, 4] > 0  # the elevator moves Qdot
    # the sensed accelerations are the rigid body's rows
    np.testing.assert_allclose(p.C[SENSED.index("Udot")], p.A[0])
    np.testing.assert_allclose(p.C[SENSED.index("Qdot")], p.A[2])


# -- the controller -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def doublet():
    return load_scenario("scenarios/pitch_doublet.yaml")


@pytest.fixture(scope="module")
def bad_gains():
    return load_scenario("scenarios/pitch_step_bad_gains.yaml")


def test_controller_jacobian_leaves_the_controller_unchanged(c182_model, c182_trim):
    from aircraft_models.states import Observation
    from controllers.base import Reference

    c = build_controller("snac_ndi+abc")
    tr = c182_trim
    obs = Observation(tr.state, 0.0, 0.0, tr.controls)
    c.reset(c182_model, obs)
    def snapshot():
        a = c.adaptation
        return c.gains, c.held_controls, a.w_u, a.w_q, a.eta_u, a.eta_q, a.sigma, c.current_gains.__func__

    before = snapshot()
    y0 = np.array([*tr.state, 0.0, 0.0, *tr.controls])
    g = controller_gains(c, 0.0, y0, Reference(tr.state.U, tr.state.theta), 0.01)
    assert snapshot() == before and c.held_controls == (0.0, 0.0)
    assert np.all(np.isfinite(g.K)) and np.all(np.isfinite(g.Kr))
    # frozen: the measured accelerations and the achieved controls do not enter
    np.testing.assert_allclose(g.K[:, 4:], 0.0, atol=1e-6)
    # at the trim the controller commands the trim
    assert g.command[0] == pytest.approx(tr.controls.elevator, abs=1e-6)
    assert g.command[1] == pytest.approx(tr.controls.thrust, rel=1e-6)


def test_ndi_at_the_papers_gains_is_stable_with_finite_margins(doublet):
    cl = linearise_loop(doublet, "ndi")
    assert np.all(cl.eigenvalues().real < 0)
    for b in ("elevator", "throttle", "theta", "U"):
        m = loop_margins(cl.loop(b))
        assert math.isfinite(m.gain_margin_db) and math.isfinite(m.phase_margin_deg), b
        assert m.gain_margin_db > 6.0 and m.phase_margin_deg > 45.0, (b, m)
    # the pitch loop tracks its command: theta/theta_cmd is 1 at zero frequency
    assert float(np.real(cl.pitch_response()(0))) == pytest.approx(1.0, abs=0.02)


def test_marginal_gains_of_fig7_leave_less_margin_and_an_unstable_linear_loop(doublet, bad_gains):
    good = loop_margins(linearise_loop(doublet, "ndi").loop("elevator"))
    cl = linearise_loop(bad_gains, "ndi")
    bad = loop_margins(cl.loop("elevator"))
    assert math.isfinite(bad.gain_margin_db) and math.isfinite(bad.phase_margin_deg)
    assert bad.gain_margin_db < good.gain_margin_db and bad.phase_margin_deg < good.phase_margin_deg
    # the linear loop is unstable (negative margins): the rate limiter bounds it, the limit cycle of Fig. 7
    assert bad.gain_margin_db < 0 and bad.phase_margin_deg < 0
    assert cl.eigenvalues().real.max() > 0


@pytest.mark.parametrize("entry", ["ndi+abc", "snac_ndi", "snac_ndi+abc", "snac_ndi_sensed+abc_desired"])
def test_adaptive_variants_frozen_at_trim_equal_ndi(doublet, entry):
    """At the trim the gains are the scenario's and the weights zero: the frozen loop is NDI's."""
    ref = linearise_loop(doublet, "ndi")
    cl = linearise_loop(doublet, entry)
    np.testing.assert_allclose(cl.gains.K, ref.gains.K, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(np.sort_complex(cl.eigenvalues()), np.sort_complex(ref.eigenvalues()), rtol=1e-6)


def test_snac_ndi_linearised_at_a_time_of_its_run_holds_its_adapted_gains(bad_gains):
    from harness.run import run_scenario

    sc = bad_gains.model_copy(update={"controllers": ["snac_ndi"], "duration_s": 20.0})
    run = run_scenario(sc).runs[0]
    cl = linearise_loop(sc, "snac_ndi", at_s=15.0, result=run)
    k = int(np.searchsorted(run.t, 15.0 - 1e-9))
    assert cl.point["gains"] == tuple(float(run.telemetry[g][k]) for g in ("ku", "kq", "ktheta"))
    assert cl.point["gains"] != (0.13, 5.0, 8.0)  # moved off the marginal gains
    assert np.all(cl.eigenvalues().real < 0)  # and the frozen loop is stable
    assert loop_margins(cl.loop("elevator")).gain_margin_db > 0


# -- every run ----------------------------------------------------------------------------------------
STEP = {"name": "pitch_step_05", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000.0},
        "duration_s": 20.0, "commands": [{"channel": "theta", "time_s": 1.0, "size": 0.5}],
        "controllers": ["ndi", "snac_ndi"]}


def test_a_half_degree_pitch_step_reports_its_margins_in_metrics_and_summary(tmp_path):
    from harness.report.results import write_results
    from harness.run import run_scenario

    outcome = run_scenario(parse_scenario(STEP))
    write_results(outcome, tmp_path / "out", plots=False, traces=False)
    doc = json.loads((tmp_path / "out" / "summary.json").read_text())
    for r in outcome.runs:
        assert r.status == "ok"
        for name in MARGIN_METRICS:
            assert name in r.metrics
        assert r.metrics["margin_elevator_gain_db"] > 6.0
        c = doc["controllers"][r.controller]
        assert c["metrics"]["margin_elevator_gain_db"] == pytest.approx(r.metrics["margin_elevator_gain_db"])
        for b in ("elevator", "throttle"):
            assert set(c["margins"][b]) >= {"gain_margin_db", "phase_margin_deg", "gain_crossover_rad_s",
                                            "phase_crossover_rad_s", "delay_margin_s"}
        assert c["margins"]["elevator"]["gain_margin_db"] == pytest.approx(r.metrics["margin_elevator_gain_db"])
        assert c["criteria"]["margin_elevator_gain_db"]["passed"] is True
        assert "MIL-F-9490D" in c["criteria"]["margin_elevator_phase_deg"]["reason"]


def test_margins_off_or_a_failed_run_give_no_margin_metrics():
    from harness.loop.simulate import RunResult
    from harness.run import run_scenario

    off = parse_scenario({**STEP, "controllers": ["ndi"], "analysis": {"margins": False}})
    r = run_scenario(off).runs[0]
    assert not any(k.startswith("margin_") for k in r.metrics) and "margins" not in r.analysis
    failed = RunResult("ndi", "analytic", np.zeros(0), {}, {}, "failed", "boom")
    assert analyse_run(parse_scenario(STEP), failed) == {"margins_skipped": "the run did not end ok (failed)"}


def test_an_infinite_gain_margin_meets_its_criterion():
    from harness.judge.verdicts import default_criteria

    c = default_criteria()["margin_throttle_gain_db"]
    assert c.evaluate(math.inf)["passed"] is True
    assert c.evaluate(3.0)["passed"] is False and c.evaluate(math.nan)["passed"] is False


# -- the command --------------------------------------------------------------------------------------
@pytest.mark.slow
def test_margins_command_prints_and_writes_bode_and_nichols_plots(tmp_path, capsys, monkeypatch):
    import yaml

    from harness.cli.main import main

    monkeypatch.chdir(tmp_path)
    f = tmp_path / "step.yaml"
    f.write_text(yaml.safe_dump({**STEP, "controllers": ["ndi"]}))
    assert main(["margins", str(f), "--out", "m"]) == 0
    text = capsys.readouterr().out
    assert "elevator" in text and "throttle" in text and "GM dB" in text
    out = tmp_path / "m"
    for b in ("elevator", "throttle", "theta", "U"):
        for kind in ("bode", "nichols"):
            assert (out / f"{kind}_ndi_{b}.png").stat().st_size > 1000
    doc = json.loads((out / "margins.json").read_text())
    assert doc["controllers"]["ndi"]["loops"]["elevator"]["gain_margin_db"] > 6.0
    assert doc["controllers"]["ndi"]["closed_loop_stable"] is True


# -- JSBSim ---------------------------------------------------------------------------------------------
@pytest.mark.jsbsim
@pytest.mark.slow
def test_jsbsim_ndi_and_snac_ndi_report_margins(doublet, bad_gains):
    from harness.run import run_scenario

    cl = linearise_loop(doublet, "ndi", plant_kind="jsbsim")
    assert np.all(cl.eigenvalues().real < 0)
    good = loop_margins(cl.loop("elevator"))
    bad = loop_margins(linearise_loop(bad_gains, "ndi", plant_kind="jsbsim").loop("elevator"))
    assert math.isfinite(good.gain_margin_db) and good.gain_margin_db > 6.0 and good.phase_margin_deg > 45.0
    assert bad.gain_margin_db < good.gain_margin_db or bad.phase_margin_deg < good.phase_margin_deg
    outcome = run_scenario(parse_scenario({**STEP, "duration_s": 12.0}), "jsbsim")
    for r in outcome.runs:
        assert r.status == "ok" and math.isfinite(r.metrics["margin_elevator_gain_db"]), r.analysis


# ------------------------------------------------------------- the gain margin predicts the nonlinear loop

def _margin_check(plant: str):
    """NDI's elevator gain margin (linearised, about the trim) against the nonlinear simulation of
    scenarios/pitch_margins.yaml's 0.5 deg pitch step with a gain k at the elevator (harness.analysis.sweep.
    GainAtBreak): 0.7 of the margin's factor settles, 1.4 of it oscillates or diverges."""
    from harness.analysis.sweep import fly_with_gain
    from harness.run import run_scenario
    from harness.scenario import load_scenario

    sc = load_scenario(Path(__file__).parents[1] / "scenarios" / "pitch_margins.yaml")
    sc = sc.model_copy(update={"controllers": ["ndi"],
                               "analysis": sc.analysis.model_copy(update={"handling_qualities": False})})
    gm_db = run_scenario(sc, plant).runs[0].metrics["margin_elevator_gain_db"]
    k = 10.0 ** (gm_db / 20.0)
    inside, outside = fly_with_gain(sc, "ndi", 0.7 * k, plant), fly_with_gain(sc, "ndi", 1.4 * k, plant)
    assert inside.status == "ok", inside.reason
    assert inside.metrics["limit_cycle_theta_pp_deg"] == 0.0 and inside.metrics["limit_cycle_Q_pp_dps"] == 0.0
    assert inside.metrics["final_swing_Q_dps"] < 0.1, inside.metrics["final_swing_Q_dps"]
    oscillates = outside.status == "ok" and (outside.metrics["limit_cycle_elevator_cmd_pp_deg"] > 0.5
                                             or outside.metrics["final_swing_Q_dps"] > 1.0)
    assert outside.status == "diverged" or oscillates, (outside.status, outside.metrics.get("final_swing_Q_dps"))
    return gm_db


def test_gain_margin_predicts_the_nonlinear_loop_analytic():
    """Measured: 20.9 dB (k 11.0); at 0.7 k the step settles (51 % overshoot), at 1.4 k the elevator command
    holds a 3.9 deg limit cycle (at k itself a 0.1 deg theta limit cycle begins)."""
    assert _margin_check("analytic") == pytest.approx(20.85, abs=0.5)


@pytest.mark.slow
@pytest.mark.jsbsim
def test_gain_margin_predicts_the_nonlinear_loop_jsbsim():
    """Measured: 7.74 dB (k 2.44, with the engine's lag measured on the FDM); at 0.7 k the step settles, at k
    Q holds a 0.9 deg/s limit cycle, at 1.4 k it diverges."""
    assert _margin_check("jsbsim") == pytest.approx(7.74, abs=1.0)


def test_fig7_is_answered_by_the_margins():
    """The reproduction report's "Fig. 7: the margins" (analytic): the marginal gains leave NDI's frozen loop
    unstable (negative gain margin) and the good ones stable with a wide margin; SNAC-NDI ends at a positive
    margin with the gains it chose, and the conclusion says the margins explain the limit cycle."""
    from harness.run import run_scenario
    from harness.scenario import load_scenario
    from harness.studies.reproduce import fig7_conclusion, fig7_margins

    sc = load_scenario(Path(__file__).parents[1] / "scenarios" / "pitch_step_bad_gains.yaml")
    outcomes = [run_scenario(sc.model_copy(update={"controllers": ["ndi", "snac_ndi"]}))]
    rows = {(r.controller, r.gains.split(" ")[0], r.at): r.gain_margin_db for r in fig7_margins(outcomes, "analytic")}
    assert rows[("ndi", "marginal", "trim")] < 0.0 < 6.0 < rows[("ndi", "good", "trim")]
    assert rows[("snac_ndi", "marginal", "trim")] == pytest.approx(rows[("ndi", "marginal", "trim")])
    end = [v for (c, _, at), v in rows.items() if c == "snac_ndi" and at.endswith(" s")]
    assert len(end) == 1 and end[0] > 0.0
    assert fig7_conclusion(fig7_margins(outcomes, "analytic"), outcomes).startswith("They explain it")
