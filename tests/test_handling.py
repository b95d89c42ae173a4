"""Handling-quality figures (harness/analysis/handling.py): the LOES fit recovers a known equivalent system,
the bandwidth and phase delay match closed forms, the Levels sit on their cited boundaries, and NDI's
swept pitch response gives finite figures."""
from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest
from scipy import optimize

from harness.analysis import handling, sweep
from harness.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
W = np.geomspace(0.1, 10, 40)
#: K, 1/T_theta2, zeta, omega_sp, tau: a Level 1 fighter-like theta/Fes and a sluggish light airplane's
KNOWN = [(3.0, 1.2, 0.6, 3.0, 0.08), (0.8, 0.7, 0.35, 1.6, 0.03), (10.0, 2.0, 1.1, 5.0, 0.15)]


def _fr(H, w=W) -> sweep.FrequencyResponse:
    return sweep.FrequencyResponse(w, H, np.ones(len(w)))


@pytest.mark.parametrize("params", KNOWN)
def test_loes_recovers_an_exact_equivalent_system(params):
    K, z, zeta, wn, tau = params
    fit = handling.loes_fit(_fr(handling.loes_response(W, K, z, zeta, wn, tau, 1)))
    assert (fit.gain, fit.inv_t_theta2, fit.zeta, fit.wn_rad_s) == pytest.approx((K, z, zeta, wn), rel=1e-5)
    assert fit.tau_s == pytest.approx(tau, abs=1e-6) and fit.cost < 1e-8


@pytest.mark.parametrize("params", KNOWN[:2])
def test_loes_recovers_it_through_noise(params):
    """0.5 dB and 2 deg of random mismatch per point (a cost of 4-8). Not the third system: with its heavy
    damping and 0.15 s delay near the band's top, zeta, tau and 1/T_theta2 trade off against each other (over
    three noise draws zeta moves 15%, 1/T_theta2 27%): the known ill-conditioning of the fit, not a fault."""
    K, z, zeta, wn, tau = params
    rng = np.random.default_rng(7)
    H = handling.loes_response(W, K, z, zeta, wn, tau, 1)
    H = H * 10 ** (rng.normal(0, 0.5, len(W)) / 20) * np.exp(1j * np.radians(rng.normal(0, 2.0, len(W))))
    fit = handling.loes_fit(_fr(H))
    assert fit.wn_rad_s == pytest.approx(wn, rel=0.05)
    assert fit.zeta == pytest.approx(zeta, rel=0.10)
    assert fit.inv_t_theta2 == pytest.approx(z, rel=0.15)
    assert fit.tau_s == pytest.approx(tau, abs=0.01)
    assert 1 < fit.cost < 20


@pytest.mark.slow
def test_loes_of_an_lti_with_a_pade_delay_and_an_attitude_command_form():
    s = control.tf("s")
    G = 4.0 * (s + 1.5) / (s * (s ** 2 + 2 * 0.5 * 2.5 * s + 2.5 ** 2)) * control.tf(*control.pade(0.1, 5))
    fit = handling.loes_fit(G)
    assert (fit.zeta, fit.wn_rad_s, fit.inv_t_theta2, fit.tau_s) == pytest.approx((0.5, 2.5, 1.5, 0.1), rel=0.02)
    # m = 0, theta/theta_cmd of an attitude-command loop with the zero held at a given value
    H = handling.loes_response(W, 2.0 * 1.8 ** 2 / 0.9, 0.9, 0.7, 1.8, 0.05, 0)
    fit0 = handling.loes_fit(_fr(H), integrator=0, inv_t_theta2=0.9)
    assert (fit0.zeta, fit0.wn_rad_s, fit0.tau_s) == pytest.approx((0.7, 1.8, 0.05), rel=1e-5)
    assert fit0.inv_t_theta2 == 0.9
    # the wrong form is seen in the cost
    assert handling.loes_fit(_fr(H), integrator=1).cost > 100 * max(fit0.cost, 1e-6)


def test_bandwidth_and_phase_delay_of_a_pure_delay_integrator():
    """K e^{-tau s} / s: phase -90 deg - tau w, so omega_135 = pi / (4 tau), omega_180 = pi / (2 tau); the
    gain 6 dB above that at omega_180 is at omega_180 / 10^(6/20); tau_p = 90 / (57.3 pi) tau ~ tau / 2."""
    tau = 0.1
    w = np.geomspace(0.01, 100, 3000)
    b = handling.attitude_bandwidth(_fr(2.0 * np.exp(-1j * w * tau) / (1j * w), w))
    assert b.phase_bandwidth_rad_s == pytest.approx(math.pi / (4 * tau), rel=1e-4)
    assert b.omega_180_rad_s == pytest.approx(math.pi / (2 * tau), rel=1e-4)
    assert b.gain_bandwidth_rad_s == pytest.approx(math.pi / (2 * tau) / 10 ** (6 / 20), rel=1e-4)
    assert b.phase_delay_s == pytest.approx(90 / (57.3 * math.pi) * tau, abs=1e-5)


def test_bandwidth_of_an_attitude_command_response_and_of_a_negative_gain():
    s = control.tf("s")
    G = 4.0 / (s ** 2 + 2 * 0.7 * 2 * s + 4) / (0.1 * s + 1)  # phase from 0 to -270 deg
    b = handling.attitude_bandwidth(G)
    grid = np.geomspace(0.1, 20, 200001)
    w135 = grid[np.argmax(np.degrees(np.unwrap(np.angle(np.asarray(G(1j * grid)).reshape(-1)))) < -135)]
    assert b.phase_bandwidth_rad_s == pytest.approx(w135, rel=1e-3)
    assert b.bandwidth_rad_s == min(b.phase_bandwidth_rad_s, b.gain_bandwidth_rad_s)
    assert handling.attitude_bandwidth(-G, sign=-1.0) == b


@pytest.mark.parametrize(("category", "zeta", "level"), [
    ("A", 0.35, 1), ("A", 0.349, 2), ("A", 1.30, 1), ("A", 1.31, 2), ("A", 0.25, 2), ("A", 0.24, 3),
    ("A", 2.01, 3), ("A", 0.14, 4), ("B", 0.30, 1), ("B", 0.29, 2), ("B", 2.0, 1), ("B", 0.19, 3),
    ("C", 0.35, 1), ("C", 0.34, 2)])
def test_short_period_damping_levels_on_mil_f_8785c_boundaries(category, zeta, level):
    assert handling.levels(zeta, 2.0, 1.0, 3.0, 0.05, category)["short_period_zeta"] == level


@pytest.mark.parametrize(("category", "cap", "wn", "level"), [
    ("A", 0.28, 2.0, 1), ("A", 0.27, 2.0, 2), ("A", 3.6, 2.0, 1), ("A", 3.7, 2.0, 2), ("A", 0.15, 2.0, 3),
    ("A", 1.0, 0.9, 2), ("A", 1.0, 0.5, 3), ("B", 0.085, 0.3, 1), ("B", 0.08, 0.3, 2), ("B", 0.03, 0.3, 3),
    ("C", 0.16, 1.0, 1), ("C", 0.15, 1.0, 2), ("C", 1.0, 0.8, 2)])
def test_cap_levels_on_mil_f_8785c_boundaries(category, cap, wn, level):
    assert handling.levels(0.7, wn, cap, 3.0, 0.05, category)["cap"] == level


@pytest.mark.parametrize(("bw", "tau", "levels"), [(2.5, 0.12, (1, 1)), (2.4, 0.13, (2, 2)), (1.4, 0.18, (3, 3)),
                                                   (3.0, 0.26, (1, 4))])
def test_bandwidth_levels_category_c(bw, tau, levels):
    lv = handling.levels(0.7, 2.0, 1.0, bw, tau, "C")
    assert (lv["bandwidth"], lv["phase_delay"]) == levels
    assert lv["overall"] == max(levels)
    assert handling.levels(0.7, 2.0, 1.0, bw, tau, "B")["bandwidth"] == lv["bandwidth"]  # B applies C's


@pytest.mark.slow
def test_handling_qualities_of_a_known_attitude_command_loop():
    """theta/theta_cmd = w^2 e^{-tau s} / (s^2 + 2 zeta w s + w^2) and gamma/theta = 1 / (T s + 1): the figures
    are w, zeta, CAP = w^2 g T / V, and the bandwidth and delay of the exact response."""
    w = np.geomspace(0.05, 50, 120)
    wn, zeta, tau, T, V, g = 2.0, 0.6, 0.04, 0.55, 168.9, 32.174
    s = 1j * w
    theta = wn ** 2 * np.exp(-tau * s) / (s ** 2 + 2 * zeta * wn * s + wn ** 2)
    th = sweep.FrequencyResponse(w, theta, np.ones(len(w)))
    fp = sweep.FrequencyResponse(w, 1 / (T * s + 1), np.ones(len(w)))
    hq = handling.handling_qualities(th, V, g, flight_path=fp)
    assert hq.short_period_wn_rad_s == pytest.approx(wn, rel=1e-3)
    assert hq.short_period_zeta == pytest.approx(zeta, rel=1e-3)
    assert hq.t_theta2_s == pytest.approx(T, rel=1e-6) and hq.t_theta2_source == "flight_path"
    assert hq.cap == pytest.approx(wn ** 2 * g * T / V, rel=2e-3)
    def phase(x):  # rad, continuous: the second-order lag (0 to -pi) and the delay
        return -math.atan2(2 * zeta * wn * x, wn ** 2 - x ** 2) - tau * x

    w180 = optimize.brentq(lambda x: phase(x) + math.pi, 0.1, 50)
    w135 = optimize.brentq(lambda x: phase(x) + 0.75 * math.pi, 0.1, 50)
    assert hq.bandwidths.omega_180_rad_s == pytest.approx(w180, rel=1e-3)
    assert hq.bandwidths.phase_bandwidth_rad_s == pytest.approx(w135, rel=1e-3)
    assert hq.phase_delay_s == pytest.approx(-(math.degrees(phase(2 * w180)) + 180) / (57.3 * 2 * w180), abs=1e-3)
    d = hq.as_dict()
    for key in ("short_period_wn_rad_s", "short_period_zeta", "cap", "bandwidth_rad_s", "phase_delay_s", "level"):
        assert key in d
    assert d["level"] == max(v for k, v in d["levels"].items() if k != "overall") and d["category"] == "B"


@pytest.mark.slow
def test_ndi_pitch_response_handling_qualities():
    """NDI (scenarios/pitch_doublet.yaml's gains) on the analytic plant, swept at its pitch command: every
    figure finite. Its attitude loop is heavily overdamped (Eq. 34's kq on the normalised pitch rate), so
    the short-period damping is over 2 and Level 3 in Category B (MIL-F-8785C 3.2.2.1.2)."""
    sc = load_scenario(ROOT / "scenarios" / "pitch_doublet.yaml")
    ps = sweep.sweep_pitch_response(sc, "ndi", "analytic")
    hq = handling.handling_qualities(ps.theta_cmd, ps.airspeed_fps, ps.g_fps2, flight_path=ps.flight_path)
    d = hq.as_dict()
    assert all(math.isfinite(d[k]) for k in ("short_period_wn_rad_s", "short_period_zeta", "cap", "bandwidth_rad_s",
                                             "phase_delay_s"))
    assert hq.short_period_zeta > 2.0 and hq.levels["short_period_zeta"] == 3
    assert hq.loes.cost < 10  # a good match (1797A: under 10-20 is hardly distinguishable)
    assert 0 < hq.phase_delay_s < 0.12 and hq.level == 3


@pytest.mark.slow
def test_the_swept_airframe_response_gives_the_linearised_short_period():
    """theta/elevator, measured in the closed loop (the ratio of the two responses to the command sweep), is
    the bare airframe's; its LOES (m = 1, 1797A's theta/Fes form) recovers the short period of the analytic
    model linearised about the trim (aircraft_models/linearise.py: 4.38 rad/s, zeta 0.88) within 5%
    (measured 1.5% and 2.3%: the fit's band 0.1-10 rad/s holds the phugoid's tail too)."""
    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.linearise import analytic_modes

    sc = load_scenario(ROOT / "scenarios" / "pitch_doublet.yaml")
    ps = sweep.sweep_pitch_response(sc, "ndi", "analytic")
    fit = handling.loes_fit(ps.theta_elevator, integrator=1)
    sp = analytic_modes(load_aircraft("cessna182"), sc.trim.airspeed_fps, sc.trim.altitude_ft).short_period
    assert fit.wn_rad_s == pytest.approx(sp.wn_rad_s, rel=0.05)
    assert fit.zeta == pytest.approx(sp.zeta, rel=0.05)
    assert fit.gain < 0  # trailing edge down pitches the nose down
