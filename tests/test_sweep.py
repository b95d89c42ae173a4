"""Frequency sweeps (harness/analysis/sweep.py), checked against independent references.

- **The reference set**: 23 loop transfer functions with known margins and 1797A bandwidth (k/(s(s+a)(s+b)),
  delayed second-order loops through a 3rd-order Pade, lightly damped modes, actuator lags, a lead). Each
  loop is closed and SIMULATED (:func:`closed_loop_error`: ``control.forced_response``'s first-order hold)
  with the sweep's multisine injected at its input, with 1% measurement noise on both recorded signals; the
  two-signal estimate must give python-control's exact margins of the LTI (``control.stability_margins``)
  within 0.5 dB and 2 deg, and the bandwidth and phase delay of :func:`exact_bandwidth` (root-finding on the
  exact phase, not the module's interpolation) within 5% and 10 ms (issue 21).
- **The nonlinear loop**: NDI at the elevator on the analytic plant (scenarios/pitch_doublet.yaml's gains):
  the wrapper is flown by the Python loop, the injection reaches the plant, and the loop response is
  coherent (> 0.9) around its crossover with finite margins.
"""
from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest
from scipy import optimize, signal

from aircraft_models.aircraft import load_aircraft
from aircraft_models.atmosphere import isa_density
from aircraft_models.states import Controls
from controllers import compiled
from harness.analysis import handling, sweep
from harness.loop import pyloop, simulate
from harness.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
DT = 0.01
s = control.tf("s")


def _pade(tau: float) -> control.TransferFunction:
    return control.tf(*control.pade(tau, 3))


def reference_loops() -> dict[str, control.TransferFunction]:
    """23 stable loops whose crossovers lie in 0.3-5 rad/s and twice omega_180 below 20 rad/s."""
    out = {}
    for k, a, b in [(2, 1, 4), (5, 1, 5), (10, 2, 5), (1, 0.5, 2), (20, 2, 10), (8, 1, 8), (3, 1, 3), (15, 3, 6)]:
        out[f"{k}/(s(s+{a})(s+{b}))"] = k / (s * (s + a) * (s + b))
    for k, a, tau in [(1, 1, 0.1), (2, 2, 0.2), (4, 3, 0.1), (1.5, 1, 0.05), (3, 4, 0.15)]:
        out[f"{k}e^-{tau}s/(s(s+{a}))"] = k / (s * (s + a)) * _pade(tau)
    for k, wn, z in [(0.5, 3, 0.2), (1.0, 4, 0.3), (2.0, 5, 0.5), (0.3, 2, 0.15)]:
        out[f"{k}wn^2/(s(s^2+2*{z}*{wn}s+{wn}^2))"] = k * wn ** 2 / (s * (s ** 2 + 2 * z * wn * s + wn ** 2))
    for k, wn, z in [(1.0, 6, 0.05), (0.6, 8, 0.1)]:  # a lightly damped mode above crossover
        mode = wn ** 2 / (s ** 2 + 2 * z * wn * s + wn ** 2)
        out[f"{k}/(s(s+1)) mode {wn} rad/s zeta {z}"] = k / (s * (s + 1)) * mode
    out["2e^-0.1s/(s(0.1s+1))"] = 2 / (s * (0.1 * s + 1)) * _pade(0.1)
    out["2e^-0.15s/(s(0.05s+1))"] = 2 / (s * (0.05 * s + 1)) * _pade(0.15)
    out["1/(s(0.2s+1)(0.1s+1))"] = 1 / (s * (0.2 * s + 1) * (0.1 * s + 1))
    out["3(s+1)/(s(s+0.2)(0.1s+1)(s+3))"] = 3 * (s + 1) / (s * (s + 0.2) * (0.1 * s + 1) * (s + 3))
    return out


REFERENCES = reference_loops()


def _at(L, w: float) -> complex:
    return complex(np.asarray(L(1j * w)).reshape(-1)[0])


def exact_bandwidth(L) -> tuple[float, float, float]:
    """(bandwidth, omega_180, phase delay) of the exact LTI by MIL-STD-1797A 4.2.1.2 (harness/analysis/handling.py's
    reading), independently: brentq on the exact phase (continued from a dense unwrapped grid) and gain."""
    w = np.geomspace(1e-3, 1e3, 20000)
    H = np.asarray(L(1j * w)).reshape(-1)
    ph = np.degrees(np.unwrap(np.angle(H)))

    def phase(x: float, near: float) -> float:
        p = math.degrees(np.angle(_at(L, x)))
        return p + 360 * round((near - p) / 360)

    def cross(level: float) -> float:
        i = np.flatnonzero((ph[:-1] - level) * (ph[1:] - level) <= 0)[0]
        return optimize.brentq(lambda x: phase(x, ph[i]) - level, w[i], w[i + 1], xtol=1e-12)

    def db(x: float) -> float:
        return 20 * math.log10(abs(_at(L, x)))

    w180, w135 = cross(-180.0), cross(-135.0)
    target = db(w180) + 6
    g = 20 * np.log10(np.abs(H))
    i180 = int(np.searchsorted(w, w180))
    j = np.flatnonzero((g[:i180 - 1] - target) * (g[1:i180] - target) <= 0)
    wg = optimize.brentq(lambda x: db(x) - target, w[j[-1]], w[j[-1] + 1], xtol=1e-12) if len(j) else math.nan
    tau = -(phase(2 * w180, ph[int(np.searchsorted(w, 2 * w180))]) + 180) / (57.3 * 2 * w180)
    return (min(wg, w135) if math.isfinite(wg) else w135), w180, tau


def closed_loop_error(L, d: np.ndarray) -> np.ndarray:
    """e = d - L e from rest, sampled at DT: the closed loop 1/(1 + L) discretised with the first-order hold
    ``control.forced_response`` uses (the input linear between samples, through the matrix exponential), then
    filtered in C (``scipy.signal.sosfilt``) where forced_response steps a Python loop: within 2e-8 of its
    output (relative to the signal's RMS, all 46 sweeps here; measured), 50x faster."""
    loop = control.ss(control.feedback(1, L))
    A, B, C, D, _ = signal.cont2discrete((loop.A, loop.B, loop.C, loop.D), DT, method="foh")
    return signal.sosfilt(signal.zpk2sos(*signal.ss2zpk(A, B, C, D)), d)


def simulated_loop(L, excitation, seed: int = 0, noise: float = 0.01) -> sweep.FrequencyResponse:
    """Close ``L`` (negative feedback), inject ``excitation`` at its input, record e = d + u_c and u_c with
    ``noise`` (relative RMS) each, and estimate L by the two-signal method."""
    d = excitation.samples(DT)
    e = closed_loop_error(L, d)
    u = e - d
    rng = np.random.default_rng(seed)
    e_m = e + rng.normal(0, noise * np.std(e), len(e))
    u_m = u + rng.normal(0, noise * np.std(u), len(u))
    return sweep.two_signal_response(d, e_m, u_m, DT, excitation)


MULTISINE = sweep.Multisine(omega_min_rad_s=0.05, omega_max_rad_s=20.0, n_lines=80, amplitude=1.0)


def test_the_reference_set_is_what_it_claims():
    assert len(REFERENCES) >= 20
    for name, L in REFERENCES.items():
        assert np.all(np.real(control.poles(control.feedback(L, 1))) < 0), name  # a stable closed loop
        gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
        assert 0.3 < wgc < 5 and 1 < gm < math.inf and 0 < pm < 90, name
        _, w180, _ = exact_bandwidth(L)
        assert 2 * w180 < MULTISINE.omega_max_rad_s, name
        assert w180 == pytest.approx(wpc, rel=1e-6), name  # the two roads to omega_180 agree


def test_the_simulation_is_python_controls_forced_response():
    """The reference simulation (closed_loop_error) is control.forced_response's, to 1e-6 of the signal's RMS,
    on the lightly damped loop and on a delayed one (their Pade zeros in the right half-plane), over 100 s."""
    d = MULTISINE.samples(DT)[:10_000]
    for name in ("1.0/(s(s+1)) mode 6 rad/s zeta 0.05", "2e^-0.15s/(s(0.05s+1))"):
        L = REFERENCES[name]
        e = np.asarray(control.forced_response(control.feedback(1, L), np.arange(len(d)) * DT, d).outputs)
        assert np.max(np.abs(closed_loop_error(L, d) - e)) < 1e-6 * np.std(e), name


def _check_against_exact(L, fr: sweep.FrequencyResponse, bw_rel: float, tau_s: float,
                         margins_from: sweep.FrequencyResponse | None = None) -> dict[str, float]:
    gm, pm, *_ = control.stability_margins(L)
    m_gm, m_pm, *_ = control.stability_margins((margins_from or fr).to_frd())
    bw, _, tau = exact_bandwidth(L)
    est = handling.attitude_bandwidth(fr)
    errors = {"gm_db": 20 * math.log10(m_gm / gm), "pm_deg": m_pm - pm,
              "bw_rel": est.bandwidth_rad_s / bw - 1, "tau_s": est.phase_delay_s - tau}
    assert abs(errors["gm_db"]) <= 0.5, errors
    assert abs(errors["pm_deg"]) <= 2.0, errors
    assert abs(errors["bw_rel"]) <= bw_rel, errors
    assert abs(errors["tau_s"]) <= tau_s, errors
    return errors


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_multisine_sweep_matches_the_exact_margins_bandwidth_and_phase_delay(name):
    L = REFERENCES[name]
    fr = simulated_loop(L, MULTISINE, seed=sorted(REFERENCES).index(name))
    _check_against_exact(L, fr, bw_rel=0.05, tau_s=0.010)


@pytest.mark.slow
def test_chirp_sweep_matches_the_exact_margins():
    """The chirp: margins from its coherent points (>= 0.8; the spline python-control fits through an FRD
    finds spurious crossings among incoherent high-frequency points), within the same tolerances; its
    coarser Welch grid (100 s Hann segments) gives the bandwidth within 6% and the phase delay within
    15 ms (measured worst 5.5% and 14.3 ms), looser than the multisine's."""
    chirp = sweep.Chirp(omega_min_rad_s=0.05, omega_max_rad_s=20.0, sweep_s=400.0, segment_s=100.0, amplitude=1.0)
    for i, (name, L) in enumerate(sorted(REFERENCES.items())):
        fr = simulated_loop(L, chirp, seed=i)
        try:
            _check_against_exact(L, fr, bw_rel=0.06, tau_s=0.015, margins_from=fr.coherent(0.8))
        except AssertionError as exc:
            raise AssertionError(f"{name}: {exc}") from None


@pytest.mark.slow
def test_a_wrong_loop_is_caught():
    """The check can fail: the estimate of one loop against another's exact answers."""
    fr = simulated_loop(REFERENCES["2/(s(s+1)(s+4))"], MULTISINE)
    with pytest.raises(AssertionError):
        _check_against_exact(REFERENCES["5/(s(s+1)(s+5))"], fr, 0.05, 0.010)


@pytest.mark.slow
def test_the_estimate_is_exact_without_noise():
    L = REFERENCES["10/(s(s+2)(s+5))"]
    fr = simulated_loop(L, MULTISINE, noise=0.0)
    exact = np.array([_at(L, w) for w in fr.omega_rad_s])
    # the simulation's first-order hold of the input at 0.01 s: within 0.5% and 0.5 deg up to 20 rad/s
    assert np.max(np.abs(fr.response / exact - 1)) < 5e-3
    assert np.min(fr.coherence) > 0.999


# --------------------------------------------------------------------------------------------- excitations

@pytest.mark.parametrize("excitation", [sweep.Multisine(amplitude=0.3), sweep.Chirp(amplitude=0.3)],
                         ids=["multisine", "chirp"])
def test_excitations_are_small_faded_and_of_the_stated_length(excitation):
    x = excitation.samples(DT)
    assert len(x) == int(round(excitation.duration_s(DT) / DT)) + 1
    assert np.max(np.abs(x)) == pytest.approx(0.3, rel=0.02)
    assert abs(x[0]) < 1e-12 and abs(x[-1]) < 1e-12  # faded in and out
    assert np.max(np.abs(x[:20])) < 0.01 * 0.3


def test_multisine_is_periodic_with_a_low_crest_factor_and_the_stated_lines():
    m = sweep.Multisine(omega_min_rad_s=0.1, omega_max_rad_s=10.0, n_lines=50, amplitude=1.0, periods=2)
    x = m.samples(DT)
    sl, kw, lines = m.analysis(DT)
    seg = x[sl]
    n_p = kw["nperseg"]
    assert np.allclose(seg[:n_p], seg[n_p:2 * n_p], atol=1e-12)
    assert np.max(np.abs(seg)) / np.sqrt(np.mean(seg ** 2)) < 1.9  # measured 1.76 (Schroeder's phases alone: 3.4)
    spectrum = np.abs(np.fft.rfft(seg[:n_p]))
    excited = np.zeros(len(spectrum), bool)
    excited[lines] = True
    assert np.all(spectrum[excited] > 1e3 * np.max(spectrum[~excited]))  # no energy off the lines
    w = 2 * math.pi * np.fft.rfftfreq(n_p, DT)[lines]
    assert w[0] == pytest.approx(0.1, rel=0.01) and w[-1] <= 10.0 and len(lines) > 30


# --------------------------------------------------------------------------------------------- the wrapper

class _Echo:
    """A minimal controller: always the trim command, with one telemetry channel."""

    name = "echo"
    telemetry_names = ("x",)

    def __init__(self) -> None:
        self.seen_theta: list[float] = []

    def reset(self, model, observation) -> None:
        pass

    def update(self, t, obs, ref, dt):
        self.seen_theta.append(obs.state.theta)
        return Controls(0.01, 200.0)

    def set_model(self, model) -> None:
        pass

    def telemetry(self):
        return (1.0,)


def test_the_wrapper_adds_records_and_delegates():
    d = sweep.SampledSignal(DT, np.array([0.0, 0.1, 0.2]))
    from aircraft_models.states import LongitudinalState, Observation

    obs = Observation(LongitudinalState(170.0, 5.0, 0.0, 0.03), 0.0, 0.0, Controls(0.01, 200.0))
    c = sweep.InjectedController(_Echo(), "elevator", d)
    assert c.update(DT, obs, None, DT) == Controls(0.11, 200.0)
    assert c.telemetry() == (1.0, 0.1, pytest.approx(0.11), 0.01)
    assert c.telemetry_names == ("x", "sweep_injection", "sweep_sent", "sweep_returned")
    thr = sweep.InjectedController(_Echo(), "throttle", d)
    assert thr.update(2 * DT, obs, None, DT) == Controls(0.01, pytest.approx(200.2))
    inner = _Echo()
    th = sweep.InjectedController(inner, "theta", d)
    assert th.update(DT, obs, None, DT) == Controls(0.01, 200.0)
    assert inner.seen_theta == [pytest.approx(0.13)] and th.telemetry()[1:] == (0.1, pytest.approx(0.13), 0.03)
    assert th.seen_theta is inner.seen_theta  # other attributes read through
    with pytest.raises(AttributeError):
        th._private  # noqa: B018
    with pytest.raises(ValueError):
        sweep.InjectedController(_Echo(), "rudder", d)


@pytest.fixture(scope="module")
def ndi_elevator_sweep():
    sc = load_scenario(ROOT / "scenarios" / "pitch_doublet.yaml")
    assert sc.plant == "analytic" and sc.dt_s == DT
    calls = []
    fly = pyloop.fly
    mp = pytest.MonkeyPatch()
    mp.setattr(pyloop, "fly", lambda *a, **k: calls.append(type(a[1]).__name__) or fly(*a, **k))
    try:
        result = sweep.sweep_loop(sc, "ndi", "analytic", "elevator")
    finally:
        mp.undo()
    return result, calls


@pytest.mark.slow
@pytest.mark.xdist_group("ndi_elevator_sweep")  # one pytest worker flies the module's sweep for both
def test_the_compiled_loop_flies_the_wrapped_controller(ndi_elevator_sweep):
    result, calls = ndi_elevator_sweep
    assert calls == []  # at a plant input the compiled loop flies it (harness.loop.step.prepare_run)
    wrapped = sweep.InjectedController(_Echo(), "elevator", sweep.SampledSignal(DT, np.zeros(1)))
    assert compiled.prepare(wrapped) is None  # not a compiled controller itself: its inner one flies, injected
    run = result.run
    assert run.status == "ok" and run.t[-1] == pytest.approx(result.excitation.duration_s(DT))
    tel = run.telemetry
    # the logged command is what the plant received: the controller's plus the injection
    assert np.allclose(run.channels["elevator_cmd_deg"], np.degrees(tel["sweep_sent"]))
    assert np.allclose(tel["sweep_sent"], tel["sweep_returned"] + tel["sweep_injection"])
    assert np.max(np.abs(tel["sweep_injection"])) == pytest.approx(math.radians(0.5), rel=0.02)
    assert "ku" in tel  # the inner controller's telemetry is kept


@pytest.mark.slow
@pytest.mark.xdist_group("ndi_elevator_sweep")
def test_ndi_elevator_loop_is_coherent_around_crossover_with_finite_margins(ndi_elevator_sweep):
    result, _ = ndi_elevator_sweep
    fr = result.response
    gm, pm, _, wpc, wgc, _ = control.stability_margins(fr.to_frd())
    assert math.isfinite(pm) and 30 < pm < 180 and math.isfinite(wgc)
    assert math.isfinite(gm) and gm > 2  # over 6 dB
    near = fr.band(wgc / 2, wgc * 2)
    assert len(near.omega_rad_s) >= 5 and np.min(near.coherence) > 0.9
    assert result.excitation.duration_s(DT) < 450  # its time is a benchmark's to judge, not a test's


def test_the_pitch_command_sweep_reaches_the_controller():
    """theta/theta_cmd of NDI at low frequency is 1 (attitude command), and the command sweep is what the
    run logs as its reference."""
    sc = load_scenario(ROOT / "scenarios" / "pitch_doublet.yaml")
    ps = sweep.sweep_pitch_response(sc, "ndi", "analytic")
    ref = np.radians(ps.run.channels["theta_ref_deg"])
    assert np.max(np.abs(ref - ref[0])) == pytest.approx(math.radians(0.5), rel=0.02)
    low = ps.theta_cmd.band(0.09, 0.11)
    assert abs(low.magnitude_db[0]) < 1.0 and np.min(ps.theta_cmd.band(0.1, 10).coherence) > 0.99
    # the flight path lags attitude by T_theta2 ~ m V / (qbar S CL_alpha) (the short-period approximation's
    # 1/T_theta2 = Z_w): the c182's, within 10% (the alpha-dot and drag terms it leaves out)
    a = load_aircraft("cessna182")
    V = ps.airspeed_fps
    qbar = 0.5 * isa_density(sc.trim.altitude_ft) * V ** 2
    t_theta2 = a.mass.weight_lbf / a.mass.g_fps2 * V / (qbar * a.geometry.wing_area_ft2 * a.aero.CL_alpha)
    assert handling.flight_path_lag(ps.flight_path) == pytest.approx(t_theta2, rel=0.10)


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["analytic", pytest.param("jsbsim", marks=pytest.mark.jsbsim)])
def test_compiled_sweeps_are_the_python_loops_to_the_bit(plant, monkeypatch):
    """A sweep at each plant input flown by the compiled loop (harness.loop.step.control_step_kernel's injection)
    and by the Python loop (HARNESS_FAST_PATH=0): every channel and telemetry column the same, bit for bit; at a
    sensed signal (theta) the Python loop flies it either way. A short multisine (about 20 s simulated)."""
    sc = load_scenario(ROOT / "scenarios" / "pitch_doublet.yaml")
    calls: list[int] = []
    fly = pyloop.fly
    monkeypatch.setattr(pyloop, "fly", lambda *a, **k: calls.append(1) or fly(*a, **k))
    for break_point in ("elevator", "throttle", "theta"):
        excitation = sweep.Multisine(omega_min_rad_s=0.5, omega_max_rad_s=10.0, n_lines=10, periods=1, settle_s=5.0,
                                     amplitude=sweep.DEFAULT_AMPLITUDE[break_point])
        assert excitation.duration_s(DT) < 25
        runs = {}
        for fast in ("1", "0"):
            monkeypatch.setenv(simulate.FAST_PATH_ENV, fast)
            calls.clear()
            runs[fast] = sweep.sweep_loop(sc, "ndi", plant, break_point, excitation).run
            assert bool(calls) == (fast == "0" or break_point == "theta"), (break_point, fast)
        a, b = runs["1"], runs["0"]
        assert a.status == b.status == "ok" and set(a.channels) == set(b.channels)
        assert set(a.telemetry) == set(b.telemetry) >= set(sweep.InjectedController.TELEMETRY)
        for c in b.channels:
            assert np.array_equal(a.channels[c], b.channels[c], equal_nan=True), (break_point, c)
        for c in b.telemetry:
            assert np.array_equal(a.telemetry[c], b.telemetry[c], equal_nan=True), (break_point, c)


@pytest.mark.jsbsim
@pytest.mark.slow
def test_ndi_elevator_sweep_on_jsbsim():
    """The same wrapper on JSBSim: the compiled JSBSim loop flies it (3.2 s for 412 s simulated, 7.9 s in the
    Python loop; measured on a loaded machine), coherent
    around its phase crossover, a finite gain margin (measured 7.3 dB at 0.55 rad/s). With the identified
    model's prop wash in NDI's inversion the loop's gain stays below 1 over the sweep (0.18-0.53 from 0.35
    to 10 rad/s): no gain crossover, so no phase margin to take (before it: 126 deg at 0.087 rad/s)."""
    sc = load_scenario(ROOT / "scenarios" / "pitch_doublet.yaml")
    calls = []
    fly = pyloop.fly
    mp = pytest.MonkeyPatch()
    mp.setattr(pyloop, "fly", lambda *a, **k: calls.append(type(a[1]).__name__) or fly(*a, **k))
    try:
        result = sweep.sweep_loop(sc, "ndi", "jsbsim", "elevator")
    finally:
        mp.undo()
    assert calls == [] and result.run.plant == "jsbsim"
    frd = result.response.to_frd()
    gm, pm, _, wpc, wgc, _ = control.stability_margins(frd)
    assert 1 < gm < math.inf
    assert 30 < pm < 180 or (pm == math.inf and np.max(np.abs(frd.fresp)) < 1.0)
    w = wgc if math.isfinite(wgc) else wpc
    near = result.response.band(w / 2, w * 2)
    assert len(near.omega_rad_s) >= 3 and np.min(near.coherence) > 0.9


@pytest.mark.slow
def test_coherence_falls_where_turbulence_swamps_the_injection():
    """The coherence is no formality: in scenarios/turbulence.yaml's continuous turbulence a 0.5 deg elevator
    injection is swamped around NDI's low crossover (measured: median 0.42 over the band, 0.001 near
    crossover), where calm air gives 1.0."""
    sc = load_scenario(ROOT / "scenarios" / "turbulence.yaml")
    fr = sweep.sweep_loop(sc, "ndi", "analytic", "elevator").response
    assert np.median(fr.coherence) < 0.8
    assert np.min(fr.band(0.1, 0.3).coherence) < 0.5
