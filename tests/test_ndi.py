"""NDI (Eqs. 20-25, 33-34) on the analytic plant: the inversion and the paper's Table 3."""
import math

import pytest

from aircraft_models.analytic import AnalyticPlant
from aircraft_models.states import Observation
from controllers.base import Gains, Reference
from controllers.ndi import NDIInversion
from harness.judge.cost import jperf
from harness.loop.simulate import ReferenceSchedule, simulate

from .conftest import build_controller, table3_initial


def _obs(state, trim):
    return Observation(state, 0.0, 0.0, trim.controls)


@pytest.mark.parametrize("prf", ["eq23", "eq34"])
def test_exact_inversion_achieves_the_pseudo_controls(c182_model, c182_trim, prf):
    """With the commanded controls applied, the model's x1' and x3' equal the desired ones."""
    inv = NDIInversion(c182_model, "exact", prf)
    state = c182_trim.state._replace(U=180.0, Q=0.004, theta=0.04)
    obs = _obs(state, c182_trim)
    x, e1, e2 = inv.normalise(obs, Reference(c182_trim.state.U, c182_trim.state.theta))
    nu1, nu3 = inv.pseudo_controls(x, e1, e2, Gains(0.2, 1.0, 2.0))
    u1, u2 = inv.invert(obs, x, nu1, nu3, (0.0, 0.0))
    u1, u2 = inv.invert(obs, x, nu1, nu3, (u1, u2))  # once more: the cross-coupling term uses the last command
    xdot = c182_model.xdot(x, (u1, u2))
    assert xdot[0] == pytest.approx(nu1, rel=1e-3)
    assert xdot[2] == pytest.approx(nu3, rel=1e-9)


def test_pitch_rate_conventions_differ_by_theta_over_q_max(c182_model, c182_trim):
    obs = _obs(c182_trim.state._replace(Q=0.01), c182_trim)
    ref = Reference(c182_trim.state.U, c182_trim.state.theta)
    out = {}
    for prf in ("eq23", "eq34"):
        inv = NDIInversion(c182_model, "exact", prf)
        x, e1, e2 = inv.normalise(obs, ref)
        out[prf] = inv.pseudo_controls(x, e1, e2, Gains(0.2, 1.0, 2.0))[1]
    assert out["eq34"] / out["eq23"] == pytest.approx(1.49 / 0.154, rel=1e-9)


def test_approximate_inverse_is_close_to_exact_near_trim(c182_model, c182_trim):
    obs = _obs(c182_trim.state._replace(U=c182_trim.state.U + 2.0), c182_trim)
    ref = Reference(c182_trim.state.U, c182_trim.state.theta)
    exact, approx = NDIInversion(c182_model, "exact", "eq34"), NDIInversion(c182_model, "approximate", "eq34")
    x, e1, e2 = exact.normalise(obs, ref)
    nu = exact.pseudo_controls(x, e1, e2, Gains(0.2, 1.0, 2.0))
    ue = exact.to_physical(*exact.invert(obs, x, *nu, (0.0, 0.0)))
    ua = approx.to_physical(*approx.invert(obs, x, *nu, (0.0, 0.0)))
    assert math.degrees(ua.elevator - ue.elevator) == pytest.approx(0.0, abs=0.05)
    assert ua.thrust == pytest.approx(ue.thrust, rel=0.03)


def _fly(c182, model, trim, row):
    res = simulate(AnalyticPlant(c182), build_controller("ndi"), model, trim,
                   table3_initial(trim, row), ReferenceSchedule(trim), 45.0, 0.01)
    assert res.status == "ok", res.reason
    return res, jperf(res.t, res.cost_signals(), trim)


@pytest.mark.parametrize("row, paper", [(1, 7.073e4), (2, 2.64e5)])
def test_ndi_reproduces_table3(c182, c182_model, c182_trim, row, paper):
    res, J = _fly(c182, c182_model, c182_trim, row)
    assert J == pytest.approx(paper, rel=0.05)
    # and it regulates: back to trim within 0.05 ft/s and 0.01 deg at 45 s
    assert res.channels["U_fps"][-1] == pytest.approx(c182_trim.state.U, abs=0.05)
    assert res.channels["theta_deg"][-1] == pytest.approx(math.degrees(c182_trim.state.theta), abs=0.01)


def test_row4_costs_more_than_row1(c182, c182_model, c182_trim):
    """Row 4 starts twice as far off as row 1; its cost must be about 4x (the paper prints it smaller)."""
    _, J1 = _fly(c182, c182_model, c182_trim, 1)
    _, J4 = _fly(c182, c182_model, c182_trim, 4)
    assert 3.0 < J4 / J1 < 4.5


def test_shipped_scenarios_fly_the_exact_inverse_and_reproduce_table3():
    """What a user flies: the Table 3 scenario files, as shipped, with their default inverse (exact,
    docs/interpretation.md section 10). NDI is within 5% of the paper on rows 1-3; the approximate
    Eq. (33) is further from the paper on each of them."""
    from pathlib import Path

    from harness.run import run_scenario
    from harness.scenario import load_scenario

    root = Path(__file__).parents[1] / "scenarios"
    for row, paper in ((1, 7.073e4), (3, 5.895e4)):
        sc = load_scenario(root / f"table3_row{row}.yaml")
        assert sc.ndi.inverse == "exact"
        exact = run_scenario(sc.model_copy(update={"controllers": ["ndi"]})).runs[0].info["jperf"]
        approx_sc = sc.model_copy(update={"controllers": ["ndi"],
                                          "ndi": sc.ndi.model_copy(update={"inverse": "approximate"})})
        approx = run_scenario(approx_sc).runs[0].info["jperf"]
        assert exact == pytest.approx(paper, rel=0.05)
        assert abs(approx - paper) > abs(exact - paper)
