"""Each metric of harness/judge/metrics.py on synthetic signals whose answer is known in closed form."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from aircraft_models.constants import G_FPS2
from harness.judge.detector import detect_oscillation
from harness.judge.metrics import (
    final_window,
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
