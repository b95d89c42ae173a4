"""Each metric of harness/judge/metrics.py on synthetic signals whose answer is known in closed form."""
import functools
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from aircraft_models.constants import G_FPS2
from harness.judge.detector import detect_oscillation
from harness.judge.metrics import (
    GustIntensity,
    chatter_time,
    final_window,
    final_window_metrics,
    gust_mean_se,
    known_metric,
    normal_load_factor,
    rate_limited,
    run_metrics,
    step_response,
)
from harness.loop.simulate import CHANNELS, RunResult

DT = 0.01


def _t(duration):
    return np.arange(round(duration / DT) + 1) * DT


def test_first_order_step():
    """y = 1 - exp(-t/tau): rise 10-90 % = tau ln 9, settling into 5 % = tau ln 20, no overshoot."""
    tau, t = 2.0, _t(40.0)
    y = 1.0 - np.exp(-t / tau)
    r = step_response(t, y, 0.0, 0.0, 1.0, band=0.05)
    assert r.rise_time_s == pytest.approx(tau * math.log(9.0), abs=0.01)
    assert r.settling_time_s == pytest.approx(tau * math.log(20.0), abs=0.01)
    assert r.overshoot_pct == 0.0
    assert r.steady_state_error < 1e-5


def test_damped_second_order_step():
    """zeta 0.4, wn 2 rad/s, step of -1.5 from 2 at t = 1 s: overshoot exp(-pi zeta / sqrt(1 - zeta^2)) = 25.4 %;
    rise and settling times are the roots of the closed-form response, found independently by brentq."""
    z, wn, t0, y0, size = 0.4, 2.0, 1.0, 2.0, -1.5
    wd, phi = wn * math.sqrt(1 - z * z), math.acos(z)

    def unit(s):  # unit step response s seconds after the step
        return 1.0 - math.exp(-z * wn * s) * math.sin(wd * s + phi) / math.sqrt(1 - z * z)

    t = _t(30.0)
    y = np.array([y0 + size * (unit(x - t0) if x >= t0 else 0.0) for x in t])
    r = step_response(t, y, t0, y0, y0 + size, band=0.05 * abs(size))
    assert r.overshoot_pct == pytest.approx(100 * math.exp(-math.pi * z / math.sqrt(1 - z * z)), abs=0.05)
    t10, t90 = brentq(lambda s: unit(s) - 0.1, 1e-6, 1.0), brentq(lambda s: unit(s) - 0.9, 0.2, 1.5)
    assert r.rise_time_s == pytest.approx(t90 - t10, abs=0.01)
    # the last time the response leaves the 5 % band: a root of |unit - 1| = 0.05 after the last excursion beyond it
    peaks = [(k * math.pi) / wd for k in range(1, 12)]
    last = max(p for p in peaks if abs(unit(p) - 1.0) > 0.05)
    nxt = last + math.pi / wd
    settling = brentq(lambda s: abs(unit(s) - 1.0) - 0.05, last, nxt)
    assert r.settling_time_s == pytest.approx(settling, abs=0.01)


def test_response_that_never_settles_has_no_settling_time():
    t = _t(20.0)
    r = step_response(t, 1.0 - np.exp(-t / 20.0), 0.0, 0.0, 1.0, band=0.05)
    assert math.isnan(r.settling_time_s) and math.isnan(r.rise_time_s)


def test_sinusoid_on_a_settled_response():
    """A 0.06 deg amplitude, 1.7 s sinusoid on a settled first-order response: the detector finds it sustained,
    with 0.12 deg peak to peak (within 2 %) and the period (within 1 %)."""
    t = _t(40.0)
    y = 2.0 + (1.0 - np.exp(-t / 3.0)) + 0.06 * np.sin(2 * math.pi * t / 1.7 + 0.3)
    sel = t >= 30.0
    osc = detect_oscillation(t[sel], y[sel])
    assert osc.sustained
    assert osc.limit_cycle_pp == pytest.approx(0.12, rel=0.02)
    assert osc.period_s == pytest.approx(1.7, rel=0.01)
    settled = detect_oscillation(t[sel], (2.0 + 1.0 - np.exp(-t / 3.0))[sel])
    assert not settled.sustained and settled.limit_cycle_pp == 0.0


def test_rate_limited_triangle_wave():
    """A triangle wave (what a rate-limited limit cycle looks like) of 0.17 peak to peak, 0.6 s period: its
    periodic component (seven harmonics: 95 % of a triangle's peak) keeps the peak to peak within 6 %, so the
    criterion judges the real swing."""
    t = _t(10.0)
    phase = (t / 0.6) % 1.0
    y = 0.17 * (2 * np.abs(phase - 0.5)) - 0.085
    osc = detect_oscillation(t, y)
    assert osc.sustained and osc.limit_cycle_pp == pytest.approx(0.17, rel=0.06)
    assert osc.period_s == pytest.approx(0.6, rel=0.01)


def test_noise_is_not_a_limit_cycle():
    """White noise (sigma 0.05 deg, raw peak to peak about 0.35) and turbulence-like low-pass noise are not
    sustained oscillations; a 0.15 deg peak to peak sinusoid under the same white noise still is, measured
    within 10 %."""
    rng = np.random.default_rng(7)
    t = _t(10.0)
    white = 0.05 * rng.standard_normal(len(t))
    osc = detect_oscillation(t, white)
    assert osc.pp > 0.25 and not osc.sustained and osc.limit_cycle_pp == 0.0
    # first-order filtered noise, 1 s correlation time
    lowpass = np.zeros(len(t))
    a = math.exp(-DT / 1.0)
    e = rng.standard_normal(len(t)) * math.sqrt(1 - a * a) * 0.2
    for k in range(1, len(t)):
        lowpass[k] = a * lowpass[k - 1] + e[k]
    assert not detect_oscillation(t, lowpass).sustained
    noisy = 0.075 * np.sin(2 * math.pi * t / 0.9) + white
    osc = detect_oscillation(t, noisy)
    assert osc.sustained and osc.limit_cycle_pp == pytest.approx(0.15, rel=0.10)


def test_decaying_oscillation_is_not_sustained():
    """A mode with damping ratio 0.2 (period 2 s) still ringing at the start of the window is a transient."""
    t = _t(10.0)
    wn = 2 * math.pi / 2.0
    y = 0.5 * np.exp(-0.2 * wn * t) * np.sin(wn * math.sqrt(1 - 0.04) * t)
    osc = detect_oscillation(t, y)
    assert osc.pp > 0.3 and not osc.sustained


def test_final_window():
    assert final_window(45.0, 0.0, [1.0]) == (35.0, 45.0)
    assert final_window(40.0, 0.0, [1.0, 28.0]) is None  # 2 s left after the settling allowance
    assert final_window(40.0, 0.0, [1.0, 25.0]) == (35.0, 40.0)  # starts 10 s after the late failure
    assert final_window(3.0, 0.0, [1.0]) is None  # too short to show whether it settled
    assert final_window(18.0, 0.0, []) == (10.0, 18.0)  # a regulation from t = 0: 10 s to settle first
    assert final_window(8.0, 0.0, []) is None


def test_rate_limiter_activity():
    """A command ramp at 8 deg/s behind a 4 deg/s limiter is limited at every step; one at 2 deg/s never."""
    t = _t(2.0)[1:]
    assert rate_limited(8.0 * t, 0.0, 4.0 * DT * (1 + 1e-9)).all()
    assert not rate_limited(2.0 * t, 0.0, 4.0 * DT * (1 + 1e-9)).any()


def test_normal_load_factor():
    """Level flight: 1 g. A steady pull-up at Q with U, W constant: n = cos(theta) + Q U / g."""
    t = _t(2.0)
    one = np.ones(len(t))
    g = G_FPS2
    level = normal_load_factor(t, 169.0 * one, 5.0 * one, 0.0 * one, 0.0 * one, g)
    assert np.allclose(level, 1.0)
    pull = normal_load_factor(t, 169.0 * one, 5.0 * one, 5.0 * one, 0.0 * one, g)
    assert np.allclose(pull, 1.0 + math.radians(5.0) * 169.0 / g)


def _run(t, **channels):
    base = {c: np.zeros(len(t)) for c in CHANNELS}
    base.update({"U_fps": 169.0 + 0 * t, "U_ref_fps": 169.0 + 0 * t, "W_fps": 5.0 + 0 * t})
    base.update(channels)
    return RunResult("x", "analytic", t, base, {}, "ok", t_end=float(t[-1]), info={"jperf": 1.0})


def test_run_metrics_names_and_units():
    """Every metric run_metrics returns is a name known_metric accepts (so scenarios may set it), in units;
    a pitch limit cycle of 0.2 deg peak to peak shows as such."""
    from aircraft_models.aircraft import load_aircraft

    t = _t(30.0)
    theta = 1.9 + 0.1 * np.sin(2 * math.pi * t / 0.6)
    run = _run(t, theta_deg=theta, theta_ref_deg=1.9 + 0 * t, elevator_deg=1.0 + 0 * t,
               elevator_cmd_deg=1.0 + 0 * t, thrust_lbf=214.0 + 0 * t, thrust_cmd_lbf=214.0 + 0 * t,
               Q_dps=np.gradient(theta, t))
    m = run_metrics(run, actuators=load_aircraft("cessna182").actuators)
    assert all(known_metric(k) for k in m), [k for k in m if not known_metric(k)]
    assert m["limit_cycle_theta_pp_deg"] == pytest.approx(0.2, rel=0.02)
    assert m["limit_cycle_theta_period_s"] == pytest.approx(0.6, rel=0.01)
    assert m["limit_cycle_elevator_cmd_pp_deg"] == 0.0
    assert m["final_window_start_s"] == pytest.approx(20.0)
    assert m["peak_abs_Q_dps"] == pytest.approx(0.1 * 2 * math.pi / 0.6, rel=0.01)
    assert m["jperf"] == 1.0 and m["elevator_rate_limited_fraction"] == 0.0
    assert not known_metric("settling_time_theta_fps") and not known_metric("colour")


# ------------------------------------------------------------------------------------------------ chatter_time

def _square(t, f_hz, amplitude, t0, duration):
    on = (t >= t0) & (t < t0 + duration)
    return np.where(on, amplitude * np.sign(np.sin(2 * math.pi * f_hz * (t - t0) + 1e-9)), 0.0)


@pytest.mark.parametrize("f_hz", [2.0, 3.0, 5.0])
def test_chatter_time_of_a_square_wave_is_its_duration(f_hz):
    """A square wave of 0.3 deg amplitude for 8 s on a constant command: the time between its first and last
    turning points, 8 s less at most one half period (tolerance: one half period and one sample)."""
    t = _t(40.0)
    x = 1.0 + _square(t, f_hz, 0.3, 16.0, 8.0)
    half = 0.5 / f_hz
    assert 8.0 - half - DT <= chatter_time(t, x) <= 8.0


def test_chatter_time_needs_fast_reversals_beyond_the_hysteresis():
    """A slow (0.3 Hz, half period 1.7 s > 0.5 s) 1 deg sine reverses too slowly: 0. A 3 Hz square wave of
    0.04 deg amplitude (0.08 deg peak to peak, under the 0.1 deg hysteresis): 0. The same at 0.15 deg: 8 s less
    a half period."""
    t = _t(40.0)
    assert chatter_time(t, np.sin(2 * math.pi * 0.3 * t)) == 0.0
    assert chatter_time(t, _square(t, 3.0, 0.04, 16.0, 8.0)) == 0.0
    assert chatter_time(t, _square(t, 3.0, 0.15, 16.0, 8.0)) == pytest.approx(8.0, abs=0.5 / 3.0)


def test_chatter_time_of_white_noise_is_short():
    """White noise of 0.05 deg sigma at the 100 Hz control rate averages to about 0.016 deg over 0.1 s: well
    under a second of chatter in 40 s (five seeds)."""
    t = _t(40.0)
    for seed in range(5):
        assert chatter_time(t, 0.05 * np.random.default_rng(seed).standard_normal(len(t))) < 1.0


# -------------------------------------------------------------------------------------- final_window_metrics

def _window_channels(t, theta, theta_ref=None, U=None, U_ref=None, elevator_cmd=None):
    one = np.ones(len(t))
    return {"theta_deg": theta, "Q_dps": np.gradient(theta, t),
            "theta_ref_deg": theta if theta_ref is None else theta_ref,
            "U_fps": 169.0 * one if U is None else U, "U_ref_fps": 169.0 * one if U_ref is None else U_ref,
            "elevator_cmd_deg": one if elevator_cmd is None else elevator_cmd}


def test_final_swing_of_a_ramp_is_zero():
    """A slow convergence is the window's line: a linear ramp in theta and the elevator command swings 0
    (within 1e-9 deg)."""
    t = _t(40.0)
    c = _window_channels(t, 2.0 + 0.05 * t, elevator_cmd=1.0 - 0.02 * t)
    m = final_window_metrics(t, c, int(np.searchsorted(t, 30.0 - 1e-9)))
    assert m["final_swing_theta_deg"] < 1e-9
    assert m["final_swing_elevator_cmd_deg"] < 1e-9
    assert m["final_swing_Q_dps"] < 1e-9


def test_final_swing_of_a_sinusoid_is_twice_its_amplitude():
    """A cosine of amplitude 0.4 deg, 1 s period, over a 10 s window (whole periods: orthogonal to the line, so
    the line is flat) on a ramp: swing 0.8 deg within 0.1 %. Q, a sine over those periods, is not orthogonal to
    the line: its swing is the peak to peak about numpy's least-squares line (within 1e-9 relative), above
    2 A omega."""
    t = _t(40.0)
    A, w = 0.4, 2 * math.pi
    c = _window_channels(t, 1.0 + 0.01 * t + A * np.cos(w * t))
    m = final_window_metrics(t, c, int(np.searchsorted(t, 30.0 - 1e-9)))
    assert m["final_swing_theta_deg"] == pytest.approx(2 * A, rel=1e-3)
    sel = t >= 30.0 - 1e-9
    q = c["Q_dps"][sel]
    residual = q - np.polyval(np.polyfit(t[sel], q, 1), t[sel])
    assert m["final_swing_Q_dps"] == pytest.approx(np.ptp(residual), rel=1e-9)
    assert m["final_swing_Q_dps"] > 2 * A * w * 0.99


def test_tracking_offset_of_a_constant_offset_is_the_offset():
    """Constant errors with no noise: theta +0.3 deg, U -2 ft/s. The batch-means standard error is 0 (within
    1e-12), so the tracking offset is the offset (within 1e-9), the mean is signed, the RMS is its size. In
    turbulence the airspeed's standard error is the Dryden gust's (gust_mean_se), and the offset shrinks by
    three of it; the gust ratios are the RMS errors over sigma_w / V (deg) and sigma_u."""
    t = _t(40.0)
    one = np.ones(len(t))
    c = _window_channels(t, 2.3 * one, theta_ref=2.0 * one, U=167.0 * one, U_ref=169.0 * one)
    i0 = int(np.searchsorted(t, 30.0 - 1e-9))
    m = final_window_metrics(t, c, i0)
    assert m["mean_error_theta_deg"] == pytest.approx(0.3, abs=1e-9)
    assert m["mean_error_U_fps"] == pytest.approx(-2.0, abs=1e-9)
    assert m["mean_error_se_theta_deg"] < 1e-12 and m["mean_error_se_U_fps"] < 1e-12
    assert m["tracking_offset_theta_deg"] == pytest.approx(0.3, abs=1e-9)
    assert m["tracking_offset_U_fps"] == pytest.approx(2.0, abs=1e-9)
    assert m["rms_error_theta_deg"] == pytest.approx(0.3, abs=1e-9)
    assert "gust_rms_theta_ratio_nd" not in m
    g = GustIntensity(sigma_u_fps=2.0, sigma_w_fps=2.0, L_u_ft=1000.0, airspeed_fps=169.0, speed_bandwidth_rad_s=0.2)
    mt = final_window_metrics(t, c, i0, g)
    se = gust_mean_se(2.0, 1000.0, 169.0, 0.2, 10.0)
    assert se > 0.1
    assert mt["mean_error_se_U_fps"] == pytest.approx(se, rel=1e-9)
    assert mt["tracking_offset_U_fps"] == pytest.approx(max(0.0, 2.0 - 3.0 * se), abs=1e-9)
    assert mt["tracking_offset_theta_deg"] == pytest.approx(0.3, abs=1e-9)  # the theta error's own: no gust floor
    assert mt["gust_rms_theta_ratio_nd"] == pytest.approx(0.3 / math.degrees(2.0 / 169.0), rel=1e-9)
    assert mt["gust_rms_U_ratio_nd"] == pytest.approx(2.0 / 2.0, rel=1e-9)


# ---------------------------------------------------------------------------------------------- gust_mean_se

def test_gust_mean_se_falls_with_the_window_and_the_bandwidth():
    """The standard deviation of a window mean of the high-passed gust: smaller over a longer window, smaller
    behind a faster loop (it follows more of the gust), proportional to sigma, 0 for no gust or no window."""
    se = functools.partial(gust_mean_se, 2.5, 1000.0, 169.0)
    by_window = [se(0.2, T) for T in (5.0, 10.0, 20.0, 40.0)]
    assert all(a > b for a, b in zip(by_window, by_window[1:])), by_window
    by_bandwidth = [se(k, 10.0) for k in (0.05, 0.2, 0.5, 1.0)]
    assert all(a > b for a, b in zip(by_bandwidth, by_bandwidth[1:])), by_bandwidth
    assert gust_mean_se(5.0, 1000.0, 169.0, 0.2, 10.0) == pytest.approx(2 * se(0.2, 10.0), rel=1e-6)
    assert gust_mean_se(0.0, 1000.0, 169.0, 0.2, 10.0) == 0.0
    assert gust_mean_se(2.5, 1000.0, 169.0, 0.2, 0.0) == 0.0


def test_gust_mean_se_against_monte_carlo():
    """Against 4000 realisations of the Dryden u gust (an Ornstein-Uhlenbeck process, sigma 2.5 ft/s, time
    constant L / V = 5.9 s, exact discretisation at 0.02 s) high-passed by s / (s + 0.2) (exact for a
    piecewise-linear input), 60 s of burn-in: the standard deviation of the 10 s window means agrees within
    5 % (the Monte Carlo's own standard error is about 1.1 %)."""
    sigma, L, V, k, T, dt = 2.5, 1000.0, 169.0, 0.2, 10.0, 0.02
    rng = np.random.default_rng(11)
    n_real, burn, n = 4000, round(60.0 / dt), round(T / dt)
    a = math.exp(-V * dt / L)
    u = sigma * rng.standard_normal(n_real)
    y = np.zeros(n_real)  # the loop's low-passed following of the gust; the error is u - y
    e_k = math.exp(-k * dt)
    c1 = 1.0 - (1.0 - e_k) / (k * dt)  # first-order hold: y(t+dt) = e y + (1 - e) u_old + c1 (u_new - u_old)
    total = np.zeros(n_real)
    for i in range(burn + n + 1):
        u_new = a * u + sigma * math.sqrt(1.0 - a * a) * rng.standard_normal(n_real)
        y = e_k * y + (1.0 - e_k) * u + c1 * (u_new - u)
        u = u_new
        if i >= burn + 1:
            total += u - y
    assert float(np.std(total / n)) == pytest.approx(gust_mean_se(sigma, L, V, k, T), rel=0.05)


def test_turbulence_judged_at_the_speed_loop_floor_the_aircraft_flies_with():
    """The Dryden standard error of the mean airspeed error is taken at the slowest speed loop a controller may
    fly: NDI's ku or SNAC-NDI's floor, the aircraft's own where the scenario sets none (the c172p's 0.14),
    the scenario's where it sets one."""
    from aircraft_models.aircraft import load_aircraft
    from harness.run import gust_intensity, trim_plant
    from harness.scenario import load_scenario

    sc = load_scenario("scenarios/turbulence.yaml")
    paper, c172p = load_aircraft("cessna182"), load_aircraft("c172p")
    trim = trim_plant("analytic", paper, sc)
    assert gust_intensity(sc, trim, paper).speed_bandwidth_rad_s == pytest.approx(min(sc.gains.ku, 0.1))
    assert c172p.snac_ndi_min_gains.ku == pytest.approx(0.14)
    assert gust_intensity(sc, trim, c172p).speed_bandwidth_rad_s == pytest.approx(min(sc.gains.ku, 0.14))
    floor = sc.snac_ndi.min_gains.model_copy(update={"ku": 0.05})
    own = sc.model_copy(update={"snac_ndi": sc.snac_ndi.model_copy(update={"min_gains": floor})})
    own.snac_ndi.model_fields_set.add("min_gains")
    assert gust_intensity(own, trim, c172p).speed_bandwidth_rad_s == pytest.approx(0.05)
