"""The analytic plant: Table 1 trim, Eq. (6)-(7) against Eq. (1), actuators, failures, exact held trim.

The contract every plant meets is tests/test_plant_contract.py."""
import math

import numpy as np
import pytest

from aircraft_models.analytic import AnalyticPlant
from aircraft_models.failures import PlantFaults
from aircraft_models.longitudinal import LongitudinalDynamics
from aircraft_models.states import Controls
from aircraft_models.trim import TrimError, steady_state, trim_level_flight


def test_trim_reproduces_table1(c182_trim):
    d = c182_trim.as_dict()
    # Table 1: 168.8063 ft/s, 5.6241 ft/s, 0 deg/s, 1.907 deg, 1 deg, 213.7816 lbf
    assert d["U_fps"] == pytest.approx(168.8063, abs=5e-4)
    assert d["W_fps"] == pytest.approx(5.6241, abs=2e-3)
    assert d["theta_deg"] == pytest.approx(1.907, abs=2e-3)
    assert d["elevator_deg"] == pytest.approx(1.0, abs=1e-3)
    assert d["thrust_lbf"] == pytest.approx(213.78, rel=5e-4)
    assert c182_trim.residual < 1e-9


@pytest.mark.parametrize("U, theta_deg, thrust, elevator, W", [
    (192.8063, 1.907, 315.0, 1.8, 1.4),  # Sec. V.B.1 desired values
    (184.6963, 1.907, 284.6, 1.547, 2.71),  # Sec. V.C.1
    (168.8063, 0.4, 145.7, 1.0, 5.67),  # Sec. V.B.2
])
def test_steady_states_match_the_papers_desired_values(c182, c182_trim, U, theta_deg, thrust, elevator, W):
    ss = steady_state(c182, U, math.radians(theta_deg), 1000.0, c182_trim.state.U, c182_trim)
    d = ss.as_dict()
    assert d["thrust_lbf"] == pytest.approx(thrust, abs=2.0)  # the fitted drag polar: within 1.7 lbf
    assert d["elevator_deg"] == pytest.approx(elevator, abs=0.02)
    assert d["W_fps"] == pytest.approx(W, abs=0.12)


def test_affine_form_equals_full_plant(c182, c182_model):
    """F(X) + G(X)U (Eqs. 6-7) equals the normalised Eq. (1) over random states and controls."""
    norm = c182_model.norm
    dyn = LongitudinalDynamics(c182, 1000.0, norm.trim.state.U)
    rng = np.random.default_rng(1)
    X, U = rng.uniform(-1.5, 1.5, (500, 4)), rng.uniform(-1.5, 1.5, (500, 2))
    xdot = c182_model.xdot(X, U)
    for i in range(len(X)):
        phys = dyn.derivatives(*norm.state_to_physical(X[i]), *norm.controls_to_physical(U[i]))
        np.testing.assert_allclose(xdot[i], np.array(phys) / np.array(norm.x_scale), rtol=1e-11, atol=1e-11)


def test_affine_form_is_zero_at_trim(c182_model):
    np.testing.assert_allclose(c182_model.xdot(np.zeros(4), np.zeros(2)), 0.0, atol=1e-9)


def test_normalisation_round_trip(c182_model, c182_trim):
    norm = c182_model.norm
    s = c182_trim.state._replace(U=180.0, Q=0.01)
    assert norm.state_to_physical(norm.state_to_normalised(s)) == pytest.approx(tuple(s), rel=1e-14)
    c = Controls(0.03, 250.0)
    assert norm.controls_to_physical(norm.controls_to_normalised(c)) == pytest.approx(tuple(c), rel=1e-14)
    # Table 2 scales: x1 = 1 is 25 ft/s, x4 = 1 is 1.49 deg
    t = c182_trim.state
    x = norm.state_to_normalised(t._replace(U=t.U + 25.0, theta=t.theta + math.radians(1.49)))
    assert x[0] == pytest.approx(1.0) and x[3] == pytest.approx(1.0)


def test_alpha_dot_is_solved_not_lagged(c182):
    """alpha-dot used inside the coefficients equals the one implied by the resulting U', W'."""
    dyn = LongitudinalDynamics(c182, 1000.0, 168.8)
    U, W = 175.0, 9.0
    Udot, Wdot, _, _ = dyn.derivatives(U, W, 0.02, 0.05, 0.0, 150.0)
    implied = (U * Wdot - W * Udot) / (U * U + W * W)
    # the Cm alpha-dot contribution only matches if alpha-dot is consistent: recompute by hand
    no_ad = c182.aero.model_copy(update={"CL_alphadot": 0.0, "Cm_alphadot": 0.0})
    dyn0 = LongitudinalDynamics(c182.model_copy(update={"aero": no_ad}), 1000.0, 168.8)
    _, _, Qdot, _ = dyn.derivatives(U, W, 0.02, 0.05, 0.0, 150.0)
    _, _, Qdot0, _ = dyn0.derivatives(U, W, 0.02, 0.05, 0.0, 150.0)
    qS_c_over_I = 0.5 * dyn.rho * (U * U + W * W) * dyn.S * dyn.cbar / dyn.iyy
    cm_ad_share = c182.aero.Cm_alphadot * implied * dyn.cbar / (2 * 168.8)
    # the lift's alpha-dot share also shifts nothing in Cm; only the Cm alpha-dot term differs
    assert Qdot - Qdot0 == pytest.approx(qS_c_over_I * cm_ad_share, rel=1e-9)


def test_elevator_rate_limit_and_servo(c182, c182_trim):
    plant = AnalyticPlant(c182)
    plant.reset(c182_trim, c182_trim.state)
    de0 = c182_trim.controls.elevator
    cmd = Controls(de0 + math.radians(5.0), c182_trim.controls.thrust)
    history = []
    for _ in range(100):  # 1 s: the 4 deg/s limiter lets 4 deg through
        history.append(math.degrees(plant.step(cmd, 0.01).observation.controls.elevator - de0))
    rates = np.diff(history) / 0.01
    assert rates.max() < 4.0 * 1.05  # the servo overshoots the limiter's ramp by a few percent at most
    assert rates[50:].mean() == pytest.approx(4.0, rel=1e-3)
    # a second-order servo trails a ramp by 2 zeta / wn seconds; the limiter's output is held over
    # each step, a half-step (0.02 deg) ahead of a continuous ramp
    lag = 4.0 * 2 * c182.actuators.elevator_servo_zeta / c182.actuators.elevator_servo_wn_rad_s
    assert history[-1] == pytest.approx(4.0 - lag + 0.02, abs=0.01)


def test_engine_lag_floor_and_ceiling(c182, c182_trim):
    plant = AnalyticPlant(c182)
    plant.reset(c182_trim, c182_trim.state)
    T0 = c182_trim.controls.thrust
    obs = plant.step(Controls(c182_trim.controls.elevator, T0 + 100.0), 0.25).observation
    assert obs.controls.thrust - T0 == pytest.approx(100.0 * (1 - math.exp(-1.0)), rel=2e-3)  # one time constant
    plant.reset(c182_trim, c182_trim.state)
    for _ in range(300):
        obs = plant.step(Controls(c182_trim.controls.elevator, 5000.0), 0.01).observation
    assert obs.controls.thrust <= c182.actuators.thrust_max_lbf + 1e-9
    plant.reset(c182_trim, c182_trim.state)
    for _ in range(300):
        obs = plant.step(Controls(c182_trim.controls.elevator, -500.0), 0.01).observation
    assert obs.controls.thrust >= 0.0


def test_thrust_and_elevator_failures_act_on_the_airframe(c182, c182_trim):
    def accel(kind, factor):
        plant = AnalyticPlant(c182)
        plant.reset(c182_trim, c182_trim.state)
        plant.set_faults(PlantFaults(**{kind: factor}))
        return plant.step(c182_trim.controls, 0.01).observation

    healthy = accel("thrust_scale", 1.0)
    failed = accel("thrust_scale", 0.66)
    assert failed.controls.thrust == pytest.approx(0.66 * healthy.controls.thrust, rel=1e-9)
    m = c182.mass.mass_slug
    assert healthy.Udot - failed.Udot == pytest.approx(0.34 * c182_trim.controls.thrust / m, rel=2e-2)
    # half the elevator leaves half its trim moment: a nose-up pitch acceleration appears
    assert accel("elevator_scale", 0.5).Qdot > 0.1


def test_rk4_step_is_rk4_of_the_rates(c182, c182_trim):
    """The compiled step (its stages as scalars) is the classical RK4 of rhs_kernel, sub-steps and the
    surface's stop included, to round-off."""
    from aircraft_models.analytic import rhs_kernel, step_kernel

    p = LongitudinalDynamics(c182, 1000.0, c182_trim.state.U).p
    x = np.array([*map(float, c182_trim.state), 0.39, 0.5, 200.0, 210.0])  # near the 0.4 rad stop, moving
    args = (334.9, 21.96, 2.0, True, False, 0.01)  # wn^2, 2 zeta wn, 1/tau, two stages, not stuck, offset
    for n in (1, 3):
        h, ref = 0.02 / n, x.copy()
        for _ in range(n):
            k1 = rhs_kernel(p, ref, 0.45, 400.0, *args)
            k2 = rhs_kernel(p, ref + 0.5 * h * k1, 0.45, 400.0, *args)
            k3 = rhs_kernel(p, ref + 0.5 * h * k2, 0.45, 400.0, *args)
            k4 = rhs_kernel(p, ref + h * k3, 0.45, 400.0, *args)
            ref = ref + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            if ref[4] > 0.4:
                ref[4], ref[5] = 0.4, 0.0
        got = step_kernel(p, x, 0.45, 400.0, 0.02, n, args[0], args[1], args[2], args[3], -0.4, 0.4, args[4],
                          args[5])
        assert np.allclose(got, ref, rtol=1e-14, atol=1e-14)
        assert got[4] == 0.4 and got[5] == 0.0  # it reached the stop
        assert np.array_equal(x[4:6], [0.39, 0.5])  # the state handed in is not changed


def test_impossible_trim_is_refused(c182):
    with pytest.raises(TrimError, match="thrust"):
        trim_level_flight(c182, 320.0, 1000.0)  # needs more thrust than the engine's ceiling
    with pytest.raises(TrimError):
        trim_level_flight(c182, 40.0, 1000.0)  # below stall: no level-flight solution


def test_held_trim_is_exact(c182, c182_trim):
    """The analytic plant's trim is exact: held 30 s, it stays to round-off (the contract allows 0.05 ft/s)."""
    plant = AnalyticPlant(c182)
    plant.reset(c182_trim, c182_trim.state)
    for _ in range(3000):
        res = plant.step(c182_trim.controls, 0.01)
    assert res.observation.state.U == pytest.approx(c182_trim.state.U, abs=1e-6)
    assert res.observation.state.theta == pytest.approx(c182_trim.state.theta, abs=1e-9)


def test_envelope_exit_names_the_airspeed(c182, c182_trim):
    plant = AnalyticPlant(c182)
    plant.reset(c182_trim, c182_trim.state._replace(U=30.0))
    res = plant.step(c182_trim.controls, 0.01)
    assert res.terminated and "airspeed" in res.reason


def test_nearest_steady_point_is_the_farthest_feasible_one_towards_the_command():
    """aircraft_models.trim.nearest_steady_point: a feasible command is its own answer (fraction 1); past the
    engine's limit the answer lies on the line from the trim, feasible, and a little farther is not."""
    import math

    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.trim import nearest_steady_point, steady_point

    ac = load_aircraft("cessna182")
    tr = trim_level_flight(ac, 168.9, 1000.0)
    U, th = tr.state.U, tr.state.theta
    p, f = nearest_steady_point(ac, tr, U, th + math.radians(2.0), 1000.0)
    assert f == 1.0 and p.state.theta == pytest.approx(th + math.radians(2.0))
    p, f = nearest_steady_point(ac, tr, U, th + math.radians(9.0), 1000.0)
    assert 0.0 < f < 1.0
    assert p.state.theta == pytest.approx(th + f * math.radians(9.0), abs=1e-9)
    assert p.controls.thrust <= ac.actuators.thrust_max_lbf
    with pytest.raises(TrimError):
        steady_point(ac, tr, U, th + (f + 1e-3) * math.radians(9.0), 1000.0)
