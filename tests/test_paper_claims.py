"""The paper's claims about SNAC-NDI and the adaptive loop, checked on the shipped scenarios
(analytic plant). Criteria are stated in each test."""
from pathlib import Path

import numpy as np
import pytest

from aircraft_models.aircraft import load_aircraft
from harness.run import run_scenario
from harness.scenario import load_scenario


def load_aircraft_for(sc):
    return load_aircraft(sc.aircraft)

SCENARIOS = Path(__file__).parents[1] / "scenarios"


def _fly(name, **changes):
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    outcome = run_scenario(sc.model_copy(update=changes) if changes else sc)
    runs = {r.controller: r for r in outcome.runs}
    assert all(r.status == "ok" for r in runs.values()), {k: r.reason for k, r in runs.items()}
    return runs


@pytest.mark.slow
@pytest.mark.parametrize("case, ndi, snac_ndi", [
    ("velocity_step", "ndi", "snac_ndi"), ("pitch_step_bad_gains", "ndi", "snac_ndi"),
    ("engine_fail", "ndi+abc", "snac_ndi+abc"), ("elevator_fail", "ndi+abc", "snac_ndi+abc"),
    ("cm_alpha_error", "ndi+abc", "snac_ndi+abc"),
    ("table3_row1", "ndi", "snac_ndi"), ("table3_row2", "ndi", "snac_ndi"), ("table3_row3", "ndi", "snac_ndi"),
])
def test_snac_ndi_costs_less_than_ndi_where_the_paper_says_so(case, ndi, snac_ndi):
    runs = _fly(case)
    assert runs[snac_ndi].info["jperf"] < runs[ndi].info["jperf"]


@pytest.mark.slow
@pytest.mark.parametrize("row", [1, 2, 3, 4])
def test_snac_ndi_sensed_is_within_10_percent_of_snac_on_table3(row):
    """The sensed reading of Sec. III.C step 3 mimics the SNAC regulator within 10% in Jperf."""
    runs = _fly(f"table3_row{row}")
    assert runs["snac_ndi_sensed"].info["jperf"] == pytest.approx(runs["snac"].info["jperf"], rel=0.10)


def _p2p(run, channel, t0):
    v = run.channels[channel][run.t >= t0]
    return float(v.max() - v.min())


def _sustained_oscillation(run, window_s=10.0):
    """The working criterion of the default verdicts (HELPERS.md): over the last 10 s, theta peak to
    peak above 0.1 deg or elevator command above 0.5 deg, with at least 4 crossings of the mean."""
    t0 = run.t[-1] - window_s
    crossings = 0
    for ch in ("theta_deg", "elevator_cmd_deg"):
        v = run.channels[ch][run.t >= t0]
        d = np.sign(v - v.mean())
        d = d[d != 0]
        crossings = max(crossings, int(np.count_nonzero(d[1:] != d[:-1])))
    big = _p2p(run, "theta_deg", t0) > 0.1 or _p2p(run, "elevator_cmd_deg", t0) > 0.5
    return big and crossings >= 4


@pytest.mark.slow
def test_readme_main_job_every_run_settles():
    """`harness run scenarios/engine_fail.yaml` (the README's main job): every controller ends without a
    sustained oscillation."""
    runs = _fly("engine_fail")
    assert {c for c, r in runs.items() if _sustained_oscillation(r)} == set()


@pytest.mark.slow
@pytest.mark.parametrize("case", ["pitch_doublet", "velocity_doublet", "offset_regulation"])
def test_adaptive_controllers_settle_in_ordinary_flight(case):
    """No failure: every shipped controller, adaptive or not, ends settled (no sustained oscillation), and
    the adaptive ones hold the final command within 1 ft/s (19 s after a 10 ft/s step; ku 0.2 is a 5 s time
    constant) and 0.05 deg. On the analytic plant the
    controllers' model is exact, so the achieved-controls corrector has nothing to learn: its weights stay
    below 1e-3."""
    runs = _fly(case)
    assert {c for c, r in runs.items() if _sustained_oscillation(r)} == set()
    for c, r in runs.items():
        if "+abc" in c:
            assert abs(r.info["final_U_error_fps"]) < 1.0 and abs(r.info["final_theta_error_deg"]) < 0.05, c
            assert np.abs(r.telemetry["abc_w_pitch"]).max() < 1e-3
            assert np.abs(r.telemetry["abc_w_velocity"]).max() < 1e-3


@pytest.mark.slow
def test_the_papers_corrector_as_written_oscillates_on_a_pitch_doublet():
    """Eq. (39) as written learns the actuators' lag as model error: on the doublet NDI with it keeps a
    sustained oscillation; the achieved-controls corrector does not (the mechanism of section 11)."""
    runs = _fly("pitch_doublet", controllers=["ndi+abc_desired", "ndi+abc"])
    assert _sustained_oscillation(runs["ndi+abc_desired"])
    assert not _sustained_oscillation(runs["ndi+abc"])


@pytest.mark.slow
def test_marginal_gains_ndi_keeps_oscillating_snac_ndi_settles():
    """Fig. 7, gains 0.13/5/8. Criterion over the last 15 s of 45: NDI's pitch angle keeps a
    peak-to-peak oscillation above 0.1 deg (and its elevator above 0.5 deg); SNAC-NDI's is below
    0.01 deg and it holds the command within 0.01 deg. The gain histories show why: SNAC-NDI
    moves kq, ktheta away from the marginal pair within seconds."""
    runs = _fly("pitch_step_bad_gains")
    ndi, sndi = runs["ndi"], runs["snac_ndi"]
    assert _p2p(ndi, "theta_deg", 30.0) > 0.1 and _p2p(ndi, "elevator_deg", 30.0) > 0.5
    assert _p2p(sndi, "theta_deg", 30.0) < 0.01
    assert abs(sndi.info["final_theta_error_deg"]) < 0.01
    kq, kth = sndi.telemetry["kq"], sndi.telemetry["ktheta"]
    assert abs(kq[-1] - 5.0) > 1.0 or abs(kth[-1] - 8.0) > 1.0


@pytest.mark.slow
@pytest.mark.parametrize("case", ["pitch_doublet", "velocity_doublet"])
def test_snac_ndi_tracks_ordinary_commands_at_lower_cost_than_ndi(case):
    """Scored against the command schedule (each segment's steady state; the harness's Jperf scores a
    doublet against its final command, trim, which charges tracking), SNAC-NDI costs less than NDI."""
    from harness.judge.cost import jperf
    from harness.run import desired_point

    sc = load_scenario(SCENARIOS / f"{case}.yaml").model_copy(update={"controllers": ["ndi", "snac_ndi"]})
    outcome = run_scenario(sc)
    cost = {}
    for r in outcome.runs:
        refU, refth = r.channels["U_ref_fps"], r.channels["theta_ref_deg"]
        edges = [0] + [i for i in range(1, len(r.t)) if (refU[i], refth[i]) != (refU[i - 1], refth[i - 1])] + [len(r.t)]
        cost[r.controller] = sum(
            jperf(r.t[a:b + 1], r.cost_signals()[a:b + 1],
                  desired_point(load_aircraft_for(sc), outcome.plant_trim,
                                float(refU[a]), np.radians(refth[a]), sc, "analytic"))
            for a, b in zip(edges[:-1], edges[1:]))
    assert cost["snac_ndi"] < cost["ndi"]


@pytest.mark.slow
@pytest.mark.parametrize("case", ["engine_fail", "elevator_fail", "cm_alpha_error"])
def test_adaptive_snac_ndi_tracks_through_failures(case):
    """By the end of the run the adaptive SNAC-NDI holds the command within 0.5 ft/s and 0.05 deg;
    its bias weights stay bounded (below 50 ft/s^2 or deg/s^2, and moving less than 5% of their peak
    over the last quarter of the run); every logged gain
    passes the Hurwitz test (ku, kq, ktheta > 0) at every step."""
    r = _fly(case)["snac_ndi+abc"]
    assert abs(r.info["final_U_error_fps"]) < 0.5
    assert abs(r.info["final_theta_error_deg"]) < 0.05
    n = len(r.t)
    for w in ("abc_w_velocity", "abc_w_pitch"):
        wt = r.telemetry[w]
        peak = np.abs(wt).max()
        assert np.isfinite(peak) and peak < 50.0  # ft/s^2, deg/s^2
        assert abs(wt[-1] - wt[3 * n // 4]) <= 0.05 * peak + 1e-9  # settled, not drifting
    for k in ("ku", "kq", "ktheta"):
        assert np.all(r.telemetry[k] > 0.0)
    # and without adaptation the same failure leaves a tracking error
    # the paper's corrector as written tracks too
    r = _fly(case)["snac_ndi+abc_desired"]
    assert abs(r.info["final_U_error_fps"]) < 0.5 and abs(r.info["final_theta_error_deg"]) < 0.05
    plain = _fly(case, controllers=["snac_ndi"])["snac_ndi"]
    assert abs(plain.info["final_U_error_fps"]) > 0.5 or abs(plain.info["final_theta_error_deg"]) > 0.05
