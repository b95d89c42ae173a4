"""SNAC-NDI's closed-form gains (Eqs. 29, 32), its reference model and gain-change rule, and the
adaptive bias correctors (Eqs. 38-39)."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize

from aircraft_models.actuators import Actuators
from aircraft_models.aircraft import load_aircraft
from aircraft_models.states import Controls, LongitudinalState, Observation
from controllers.base import Reference
from controllers.bias_corrector import AchievedControlsCorrector
from controllers.bias_corrector import DesiredAccelerationCorrector as BiasCorrector
from controllers.snac_ndi import gain_ku, gains_kq_ktheta
from harness.scenario import ScenarioError, parse_scenario

from .conftest import build_controller, default_inversion

RNG = np.random.default_rng(7)
CASES = [tuple(RNG.normal(size=5)) for _ in range(20)]


@pytest.mark.parametrize("kp, y1, y1dot, r1, r2", [(abs(c[0]) + 0.1, c[1], c[2], 10.0, 1.0) for c in CASES])
def test_eq29_minimises_eq28(kp, y1, y1dot, r1, r2):
    def J(k):  # Eq. (28) with NDI's y1' = -ku y1
        return 0.5 * r1 * (y1dot - (-k[0] * y1)) ** 2 + 0.5 * r2 * (k[0] - kp) ** 2

    best = minimize(J, [kp], method="BFGS", options={"gtol": 1e-12}).x[0]
    assert gain_ku(kp, y1, y1dot, r1, r2) == pytest.approx(best, abs=1e-6)


@pytest.mark.parametrize("c", CASES)
def test_eq32_minimises_eq30(c):
    kq_p, kth_p, s, y2, y2dd = abs(c[0]) + 0.5, abs(c[1]) + 0.5, c[2], c[3], 3 * c[4]
    r1, r2 = 10.0, 1.0

    def J(k):  # Eq. (30) with NDI's y2'' = -kq s - ktheta y2
        return 0.5 * r1 * (y2dd + k[0] * s + k[1] * y2) ** 2 + 0.5 * r2 * ((k[0] - kq_p) ** 2 + (k[1] - kth_p) ** 2)

    best = minimize(J, [kq_p, kth_p], method="BFGS", options={"gtol": 1e-12}).x
    kq, kth = gains_kq_ktheta(kq_p, kth_p, s, y2, y2dd, r1, r2)
    np.testing.assert_allclose([kq, kth], best, atol=1e-6)
    # and it is a fixed point of the paper's printed pair, each in terms of the other (Eq. 32)
    assert kq == pytest.approx((r2 * kq_p - r1 * (y2dd * s + kth * s * y2)) / (r1 * s * s + r2))
    assert kth == pytest.approx((r2 * kth_p - r1 * (y2dd * y2 + kq * s * y2)) / (r1 * y2 * y2 + r2))


def test_gains_stay_put_at_the_origin():
    assert gain_ku(0.2, 0.0, 0.0, 10, 1) == 0.2
    assert gains_kq_ktheta(1.0, 2.0, 0.0, 0.0, 0.0, 10, 1) == (1.0, 2.0)


def _obs(Udot, Qdot):
    return Observation(LongitudinalState(168.8, 5.6, 0.0, 0.033), Udot, Qdot, Controls(0.0, 200.0))


def test_bias_corrector_update_law(c182_model):
    """One step of Eq. (38): W <- W + (-sigma W + eta E), E = desired - achieved (Eq. 39)."""
    inv = default_inversion(c182_model)
    abc = BiasCorrector(0.01, 0.13, sigma=1e-4)
    nu1, nu3 = 0.04, 0.5  # normalised x1', x3'
    Udot_des, Qdot_des = nu1 * inv.xs[0], math.degrees(nu3 * inv.xs[2])
    out = abc.correct(_obs(0.0, 0.0), nu1, nu3, inv, 0.01)
    assert out == pytest.approx((nu1, nu3))  # no previous command yet: nothing learnt
    achieved_U, achieved_Q = 0.3 * Udot_des, math.radians(0.5 * Qdot_des)
    out = abc.correct(_obs(achieved_U, achieved_Q), nu1, nu3, inv, 0.01)
    assert abc.w_u == pytest.approx(0.01 * 0.7 * Udot_des)
    assert abc.w_q == pytest.approx(0.13 * 0.5 * Qdot_des)
    assert out[0] * inv.xs[0] == pytest.approx(Udot_des + abc.w_u)
    assert math.degrees(out[1] * inv.xs[2]) == pytest.approx(Qdot_des + abc.w_q)


def test_bias_corrector_converges_to_the_shortfall_and_stays_bounded(c182_model):
    """Against a plant that delivers its command less a constant 1.5 ft/s^2, the weight converges
    to that shortfall; sigma-modification bounds it below eta E / sigma."""
    inv = default_inversion(c182_model)
    abc = BiasCorrector(0.01, 0.13, sigma=1e-4)
    nu1 = 0.02
    Udot = 0.0
    for _ in range(5000):
        corrected, _ = abc.correct(_obs(Udot, 0.0), nu1, 0.0, inv, 0.01)
        Udot = corrected * inv.xs[0] - 1.5
    assert abc.w_u == pytest.approx(1.5, rel=0.02)
    assert abs(abc.w_q) < 1e-12


def _trim_obs(model, **changes):
    t = model.norm.trim
    return Observation(t.state._replace(**changes), 0.0, 0.0, t.controls)


@pytest.mark.parametrize("reading", ["commanded", "offset"])
def test_reference_model_restart_at_a_command(c182, c182_model, reading):
    """Sec. III.C step 3: at a new command the model's states are assigned to the commanded value
    (the commanded point's deviation from trim, +1 normalised here), not the aircraft's offset from it
    (-1, the earlier reading kept as 'offset')."""
    ctrl = build_controller({"commanded": "snac_ndi", "offset": "snac_ndi_offset"}[reading])
    assert ctrl.reference_model == reading
    obs = _trim_obs(c182_model)
    ctrl.reset(c182_model, obs)
    t = c182_model.norm.trim
    ctrl.update(0.0, obs, Reference(t.state.U, t.state.theta), 0.01)
    assert ctrl._xm == pytest.approx([0, 0, 0, 0], abs=1e-9)  # at trim, nothing to regulate
    ctrl.update(0.01, obs, Reference(t.state.U + 25.0, t.state.theta), 0.01)
    # _xm has been advanced one step since the restart; the restart value is 1 step back
    x1 = ctrl._xm[0]
    assert x1 == pytest.approx(1.0 if reading == "commanded" else -1.0, abs=0.01)
    assert ctrl._xm[3] == pytest.approx(0.0, abs=0.01)


def test_regulation_starts_the_model_at_the_aircraft(c182, c182_model):
    """With no command (Table 3) the model starts where the aircraft is."""
    ctrl = build_controller("snac_ndi")
    t = c182_model.norm.trim
    obs = _trim_obs(c182_model, U=t.state.U + 12.5)
    ctrl.reset(c182_model, obs)
    ctrl.update(0.0, obs, Reference(t.state.U, t.state.theta), 0.01)
    assert ctrl._xm[0] == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize("rule", ["clip", "reject"])
def test_gain_change_rule_bounds_every_step(c182, c182_model, rule):
    """Far from trim Eq. (32) proposes large jumps: 'clip' moves each gain by at most the bound,
    'reject' keeps the previous gains; neither ever moves a gain by more than the bound."""
    ctrl = build_controller("snac_ndi", snac_ndi={"gain_change": {"rule": rule, "max_per_step": 0.1}})
    t = c182_model.norm.trim
    obs = _trim_obs(c182_model)
    ctrl.reset(c182_model, obs)
    ref = Reference(t.state.U, t.state.theta + math.radians(3.0))
    prev = ctrl.gains
    moved = False
    for k in range(50):
        ctrl.update(0.01 * k, obs, ref, 0.01)
        g = ctrl.gains
        assert max(abs(a - b) for a, b in zip(g, prev)) <= 0.1 + 1e-9
        moved |= g != prev
        prev = g
    assert all(v > 0 for v in prev)
    if rule == "clip":
        assert moved


def test_old_max_gain_change_reads_as_reject(tmp_path):
    base = {"name": "x", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
            "duration_s": 1, "controllers": ["snac_ndi"]}
    sc = parse_scenario({**base, "snac_ndi": {"max_gain_change": 0.7}})
    assert (sc.snac_ndi.gain_change.rule, sc.snac_ndi.gain_change.max_per_step) == ("reject", 0.7)
    assert parse_scenario(base).snac_ndi.gain_change.rule == "clip"
    with pytest.raises(ScenarioError, match="snac_ndi.gain_change.rule"):
        parse_scenario({**base, "snac_ndi": {"gain_change": {"rule": "freeze"}}})


def test_achieved_controls_corrector_does_not_learn_actuator_lag(c182, c182_model):
    """Commanded and achieved elevator differ (rate limit, servo) but the model predicts the measured
    acceleration exactly for the achieved controls: nothing is learnt. The paper's Eq. (39) learns the
    difference between desired and achieved acceleration."""
    inv = default_inversion(c182_model)
    t = c182_model.norm.trim
    abc = AchievedControlsCorrector(Actuators(c182.actuators), 0.01, 0.13, sigma=1e-4, max_weight_velocity=20.0,
                                    max_weight_pitch=200.0)
    paper = BiasCorrector(0.01, 0.13, sigma=1e-4)
    x = (0.1, 0.0, 0.2, 0.1)
    state = t.state._replace(U=t.state.U + 0.1 * inv.xs[0], Q=t.state.Q + 0.2 * inv.xs[2],
                             theta=t.state.theta + 0.1 * inv.xs[3])
    achieved = t.controls._replace(elevator=t.controls.elevator + math.radians(0.5))
    xdot = c182_model.xdot(x, inv.normalised_controls(achieved))
    obs = Observation(state, xdot[0] * inv.xs[0], xdot[2] * inv.xs[2], achieved)
    command = t.controls._replace(elevator=t.controls.elevator + math.radians(3.0))  # what was asked
    for _ in range(20):
        abc.correct(obs, 0.0, 1.0, inv, 0.01, command)
        paper.correct(obs, 0.0, 1.0, inv, 0.01, command)
    assert abs(abc.w_q) < 1e-6 and abs(abc.w_u) < 1e-2  # the engine model's thrust settles on the command
    assert abs(paper.w_q) > 1.0


def test_achieved_controls_corrector_learns_a_thrust_shortfall_and_stays_bounded(c182, c182_model):
    """An engine giving 66% of the thrust the engine model expects: the velocity weight converges to the
    missing acceleration (per-sample rate 0.01, time constant 1 s) and never exceeds its bound."""
    inv = default_inversion(c182_model)
    t = c182_model.norm.trim
    abc = AchievedControlsCorrector(Actuators(c182.actuators), 0.01, 0.13, sigma=1e-4, max_weight_velocity=5.0,
                                    max_weight_pitch=200.0)
    x = (0.0, 0.0, 0.0, 0.0)
    healthy = c182_model.xdot(x, (0.0, 0.0))[0] * inv.xs[0]
    failed = t.controls._replace(thrust=0.66 * t.controls.thrust)
    shortfall = healthy - c182_model.xdot(x, inv.normalised_controls(failed))[0] * inv.xs[0]
    obs = Observation(t.state, healthy - shortfall, 0.0, failed)
    abc.correct(Observation(t.state, healthy, 0.0, t.controls), 0.0, 0.0, inv, 0.01, None)  # healthy start
    for _ in range(1000):
        abc.correct(obs, 0.0, 0.0, inv, 0.01, t.controls)
    assert shortfall > 0.5
    assert abc.w_u == pytest.approx(shortfall, rel=0.01)
    abc.w_max = (0.5, 200.0)
    abc.correct(obs, 0.0, 0.0, inv, 0.01, t.controls)
    assert abc.w_u == 0.5


@pytest.mark.parametrize("aircraft", ["cessna182", "c172p"])
def test_reference_model_asks_less_of_the_speed_loop_than_ndi(aircraft):
    """What SNAC-NDI's cost advantage rests on (docs/snac.md, The c172p critic's weights): Eq. 42 is
    almost all thrust, and the critic's speed mode sets ku. On a +10 ft/s command the gains the reference
    model asks for stay below NDI's ku (0.2) on both aircraft; the c172p critic trained with the paper's
    weights asked for 0.28. The pitch loop still moves above NDI's ktheta (2) on a pitch command."""
    from harness.assembly import controller_model

    schema_floor = {"min_gains": {"ku": 0.1, "kq": 0.5, "ktheta": 1.0}}  # below the critic's ask (c172p's own: 0.14)
    ctrl = build_controller("snac_ndi", aircraft, snac_ndi=schema_floor)
    ac = load_aircraft(aircraft)
    model = controller_model(ac, ac.design_condition.airspeed_fps, ac.design_condition.altitude_ft)
    t = model.norm.trim
    obs = _trim_obs(model)
    peaks = []
    for ref in (Reference(t.state.U + 10.0, t.state.theta), Reference(t.state.U, t.state.theta + math.radians(2))):
        ctrl.reset(model, obs)
        ctrl.update(0.0, obs, Reference(t.state.U, t.state.theta), 0.01)
        gains = []
        for k in range(1, 500):
            ctrl.update(0.01 * k, obs, ref, 0.01)
            gains.append(ctrl.gains)
        peaks.append(np.max(np.array(gains[10:]), axis=0))  # from 0.1 s: the run's initial gains are NDI's
    (ku_speed, _, _), (_, _, kth_pitch) = peaks
    assert 0.1 < ku_speed < 0.17
    assert kth_pitch > 4.0


def test_critic_weights_come_from_the_aircraft_data():
    """c172p's critic is trained with its data's Eq. 13 weights; an aircraft without them (cessna182)
    keeps the paper's, so its settings, key and shipped critic are unchanged."""
    from controllers.base import QC_PAPER, RC_PAPER
    from controllers.snac import SNACSettings, cached_critic, critic_settings

    c172p, c182 = load_aircraft("c172p"), load_aircraft("cessna182")
    assert critic_settings(c182) == SNACSettings()
    st = critic_settings(c172p)
    assert (st.qc, st.rc) == (c172p.critic_weights.qc, c172p.critic_weights.rc) != (QC_PAPER, RC_PAPER)
    assert cached_critic(c172p).rc == st.rc  # the shipped c172p critic was trained with them


def test_gain_floor_from_the_scenario_else_the_aircraft_else_the_schema():
    """c172p's data carry SNAC-NDI's floor for it; a scenario that sets one wins; cessna182 keeps the schema's."""
    c172p = load_aircraft("c172p").snac_ndi_min_gains
    assert tuple(build_controller("snac_ndi", "c172p").floor) == (c172p.ku, c172p.kq, c172p.ktheta)
    set_floor = {"min_gains": {"ku": 0.0, "kq": 0.0, "ktheta": 0.0}}
    assert tuple(build_controller("snac_ndi+abc", "c172p", snac_ndi=set_floor).floor) == (0.0, 0.0, 0.0)
    assert tuple(build_controller("snac_ndi", "cessna182").floor) == (0.1, 0.5, 1.0)
    # a scenario that sets another snac_ndi option only still gets the aircraft's floor
    assert tuple(build_controller("snac_ndi", "c172p", snac_ndi={"r1": 5.0}).floor) == (c172p.ku, c172p.kq,
                                                                                         c172p.ktheta)


def test_critic_weights_that_weight_no_state_are_refused(tmp_path):
    import yaml

    from aircraft_models.aircraft import DATA_DIR, AircraftDataError

    raw = yaml.safe_load((DATA_DIR / "c172p.yaml").read_text())
    raw["critic_weights"] = {"qc": [0, 0, 0, 0], "rc": [2.5, 2.5]}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(AircraftDataError, match="critic_weights.*qc weights no state"):
        load_aircraft(path)
