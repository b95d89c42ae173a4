"""The judging (harness.run.judge_run: harness/judge/metrics.py and harness/judge/verdicts.py) gives the values it
gave before it was made fast, on stored runs and synthetic signals.

tests/data/judge_runs.npz holds the logged channels the metrics read of a few analytic runs (a sustained
limit cycle, sensor noise, turbulence, failures, initial offsets, doublets, a stuck surface, one run cut
short as diverged); tests/data/judge_runs.json the metrics, evaluated criteria and verdicts that the
implementation at commit 624d62c computed from exactly those stored channels
(tests/data/make_judge_fixture.py). Inputs are stored, not re-flown, so the comparison is of the judging
arithmetic alone.

Tolerance: :data:`RTOL` relative (with :data:`ATOL` absolute for values that are zero up to rounding).
Where the arithmetic is the same the values agree to the last bits; the oscillation detector's least-squares
fits and frequency refinement are computed in a different order (harmonics by angle-addition recurrences,
the normal equations summed in one pass), which moves their results by about 1e-12 relative of the fitted
amplitude. Counts, flags and verdicts are compared exactly.
"""
from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from aircraft_models.aircraft import load_aircraft
from harness.judge import detector, metrics
from harness.judge.detector import detect_oscillation
from harness.loop.simulate import RunResult
from harness.run import criteria_for, judge_run
from harness.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data"
RTOL, ATOL = 1e-9, 1e-12


@cache
def _fixture() -> tuple[dict, dict[str, np.ndarray]]:
    with np.load(DATA / "judge_runs.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return json.loads((DATA / "judge_runs.json").read_text()), arrays


def stored_run(i: int, record: dict, arrays: dict[str, np.ndarray]) -> RunResult:
    """Run ``i`` of the fixture as a RunResult (the stored channels in float64)."""
    def group(prefix: str) -> dict[str, np.ndarray]:
        return {k[len(prefix):]: np.asarray(v, dtype=float) for k, v in arrays.items() if k.startswith(prefix)}

    info = {k: (float(v) if not isinstance(v, str) else float(v)) for k, v in record["info"].items()}
    return RunResult(record["controller"], "analytic", np.asarray(arrays[f"{i}/t"], dtype=float),
                     group(f"{i}/channels/"), group(f"{i}/telemetry/"), record["status"], info=info)


def rejudge(result: RunResult, scenario: str, alpha_trim: float) -> RunResult:
    """Judge ``result`` as harness.run.run_scenario judges a run of ``scenario`` (its criteria, aircraft)."""
    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml")
    criteria = criteria_for(sc)
    judge_run(result, sc, criteria, load_aircraft(sc.aircraft),
              SimpleNamespace(alpha=alpha_trim, airspeed_fps=sc.trim.airspeed_fps))
    return result


def _value(v) -> float:
    return float(v)  # JSON holds non-finite values as their repr ('nan', 'inf')


def _same(new: float, old: float) -> bool:
    if math.isnan(old):
        return math.isnan(new)
    return math.isclose(new, old, rel_tol=RTOL, abs_tol=ATOL)


def _runs():
    data, _ = _fixture()
    return [(i, r) for i, r in enumerate(data["runs"])]


@pytest.mark.parametrize("i, record", _runs(), ids=[f"{r['scenario']}-{r['controller']}-{r['status']}"
                                                    for _, r in _runs()])
def test_metrics_and_verdict_as_before(i, record):
    """Every stored metric as before; the metrics added since (:data:`ADDED`) besides; every stored
    criterion judged as before, and the verdict as before unless a criterion added since decides it
    (:data:`MOVED`)."""
    _, arrays = _fixture()
    result = rejudge(stored_run(i, record, arrays), record["scenario"], record["alpha_trim"])
    old = {k: _value(v) for k, v in record["metrics"].items()}
    assert set(old) <= set(result.metrics)
    assert all(_added(k) for k in set(result.metrics) - set(old)), sorted(set(result.metrics) - set(old))
    bad = {k: (result.metrics[k], v) for k, v in old.items() if not _same(result.metrics[k], v)}
    assert not bad, bad
    key = (record["scenario"], record["controller"], record["status"])
    assert result.verdict == MOVED.get(key, (record["verdict"], None))[0], result.verdict_reason
    if key in MOVED:
        assert MOVED[key][1] in result.verdict_reason
    assert {k: result.criteria[k]["passed"] for k in record["passed"]} == record["passed"]


#: metric-name prefixes added to run_metrics after the fixture was recorded (issue 20: final-window swings,
#: tracking offsets and RMS errors, saturation over the final window, chatter, gust ratios)
ADDED = ("final_swing_", "mean_error_", "tracking_offset_", "rms_error_", "thrust_limited_final_",
         "elevator_limited_final_", "elevator_chatter_", "gust_rms_", "duration_for_final_window_",
         "margin_")  # issue 21: the stability margins (harness.analysis)
#: fixture runs whose verdict a criterion added since decides: (scenario, controller, status) -> (verdict,
#: the criterion in its reason)
MOVED: dict[tuple[str, str, str], tuple[str, str]] = {
    # the stored run is 20 s: its gust at 5-7 s leaves a 3 s window (the shipped scenario now flies 30 s)
    ("turbulence", "ndi", "ok"): ("undetermined", "no final window"),
}


def _added(name: str) -> bool:
    return name.startswith(ADDED)


def synthetic() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Closed-form signals over a 10 s window at 100 Hz (what detect_oscillation sees in a run)."""
    t = 30.0 + 0.01 * np.arange(1001)
    w = 2.0 * math.pi / 1.7
    x = t - t[0]
    return {"sine": (t, 0.3 * np.sin(w * x) + 0.01 * x),
            "triangle": (t, 0.2 * (2.0 / math.pi) * np.arcsin(np.sin(w * x + 0.3))),
            "decaying": (t, np.exp(-0.4 * x) * np.cos(w * x)),
            "two_tones": (t, np.sin(2.0 * math.pi * 0.45 * x) + 0.8 * np.sin(2.0 * math.pi * 0.55 * x)),
            "ramp": (t, 1.0 + 0.02 * x + 0.001 * x * x),
            "short": (t[:12], np.sin(t[:12]))}


@pytest.mark.parametrize("name", sorted(synthetic()))
def test_oscillation_as_before(name):
    data, _ = _fixture()
    old = data["oscillation"][name]
    new = detect_oscillation(*synthetic()[name])
    assert new.sustained == old["sustained"]
    assert new.crossings == old["crossings"]
    for k in ("pp", "rms", "periodic_pp", "period_s", "persistence", "explained"):
        assert _same(getattr(new, k), _value(old[k])), (k, getattr(new, k), old[k])


def _window(i: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The final 10 s of fixture run ``i``: its time and the five signals the detector reads."""
    data, arrays = _fixture()
    r = stored_run(i, data["runs"][i], arrays)
    sel = r.t >= r.t[-1] - 10.0 - 1e-9
    return r.t[sel], np.stack([r.channels[k][sel] for k in ("theta_deg", "U_fps", "Q_dps", "elevator_cmd_deg",
                                                            "W_fps")])


def test_batch_equals_one_signal_at_a_time():
    t, Y = _window()
    assert detector.detect_oscillations(t, Y) == [detector.detect_oscillation(t, y) for y in Y]


def test_rotated_phasors_equal_exact_evaluation(monkeypatch):
    """Rotating cos and sin from sample to sample (ANCHOR) against evaluating them at every sample."""
    t, Y = _window()
    rotated = detector.detect_oscillations(t, Y)
    monkeypatch.setattr(detector, "ANCHOR", 1)
    exact = detector.detect_oscillations(t, Y)
    for a, b, y in zip(rotated, exact, Y):
        assert (a.sustained, a.crossings, a.period_s) == (b.sustained, b.crossings, b.period_s)
        for k in ("periodic_pp", "persistence", "explained"):  # RTOL, and ATOL of the signal's magnitude
            assert math.isclose(getattr(a, k), getattr(b, k), rel_tol=RTOL, abs_tol=ATOL * float(np.max(np.abs(y)))), k


def test_irregular_sampling_is_evaluated_exactly():
    """Jittered sample times (beyond detector.UNIFORM) take the exact path and still find the limit cycle."""
    t = 0.01 * np.arange(1001) + 1e-4 * np.sin(np.arange(1001))
    assert not detector._uniform(t)
    osc = detector.detect_oscillation(t, 0.2 * np.sin(2.0 * math.pi * t / 1.3))
    assert osc.sustained and osc.period_s == pytest.approx(1.3, rel=2e-3)
    assert osc.periodic_pp == pytest.approx(0.4, rel=1e-3)


def test_singular_normal_equations_fall_back_to_least_squares():
    """At f = 0 the harmonic columns repeat the constant (cos) or vanish (sin): the compiled Cholesky and
    LAPACK refuse the normal equations, the SVD answers (numpy's least squares, minimum norm)."""
    x = np.linspace(-5.0, 5.0, 101)
    y = np.random.default_rng(3).standard_normal(101)
    A = np.empty((3 + 2 * 2, 101))
    detector._design_kernel(x, 0.0, 2, detector.ANCHOR, A)
    G, b = detector._normals_kernel(A, y)
    assert not detector._cholesky_solve(G[0], b[0], np.empty(7))
    coef = detector._solve(G, b, A, y)
    for c, s in zip(coef, (slice(0, 101), slice(0, 50), slice(50, 101))):
        assert np.allclose(c, np.linalg.lstsq(A[:, s].T, y[s], rcond=None)[0], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("jitter", [0.0, 1e-3])
def test_gradient_and_nan_extrema_as_numpy(jitter):
    t = 0.01 * np.arange(500) + jitter * np.cos(np.arange(500))
    f = np.sin(3.0 * t) + t * t
    assert np.allclose(metrics._gradient_kernel(f, t), np.gradient(f, t), rtol=1e-14, atol=0.0)
    f[[3, 70]] = np.nan
    assert metrics._minmax(f) == (float(np.nanmin(f)), float(np.nanmax(f)))
    assert all(math.isnan(v) for v in metrics._minmax(np.full(4, np.nan)))


@pytest.mark.parametrize("case", ["flight", "tumbling", "nan"])
def test_envelope_as_numpy(case):
    """Peak alpha excursion and minimum airspeed from the extremes of W/U and U^2 + W^2 against every sample."""
    data, arrays = _fixture()
    c = stored_run(5, data["runs"][5], arrays).channels
    U, W = c["U_fps"].copy(), c["W_fps"].copy()
    if case == "tumbling":
        U[1000:1100] *= -1.0
    elif case == "nan":
        W[2000] = np.nan
    alpha = np.degrees(np.arctan2(W, U))
    for trim in (0.03, None):
        a0 = math.degrees(trim) if trim is not None else float(alpha[0])
        peak, v_min = metrics._envelope_kernel(U, W, a0 if trim is not None else 0.0, trim is not None)
        assert math.isclose(peak, float(np.nanmax(np.abs(alpha - a0))), rel_tol=1e-15)
        assert math.isclose(v_min, float(np.nanmin(np.hypot(U, W))), rel_tol=1e-15)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_signal_as_numpy(bad):
    """A signal with a non-finite sample has numpy's peak to peak and RMS and no oscillation."""
    t = 0.01 * np.arange(1001)
    y = np.sin(2.0 * t)
    y[[0, 500]] = bad
    osc = detector.detect_oscillation(t, y)
    with np.errstate(invalid="ignore"):
        expected = (float(np.ptp(y)), float(np.std(y)))
    assert np.array_equal([osc.pp, osc.rms], expected, equal_nan=True)
    assert (osc.periodic_pp, osc.sustained) == (0.0, False)


@pytest.mark.slow
def test_windows_of_other_lengths_in_turn():
    """The detector's scratch buffers (kept per thread) give each window the answer it gives alone."""
    t, Y = _window()
    alone = [detector.detect_oscillations(t[:m], Y[:, :m]) for m in (1001, 700, 1001, 513)]
    again = [detector.detect_oscillations(t[:m], Y[:, :m]) for m in (513, 1001, 700, 1001)]
    assert alone[0] == alone[2] == again[1] == again[3]
    assert alone[1] == again[2] and alone[3] == again[0]


def test_metric_order_as_before():
    """The metrics come in the order they did (results tables take their columns from it)."""
    data, arrays = _fixture()
    for i, record in enumerate(data["runs"]):
        result = rejudge(stored_run(i, record, arrays), record["scenario"], record["alpha_trim"])
        assert [k for k in result.metrics if not _added(k)] == list(record["metrics"])
        assert list(result.metrics)[:len(record["metrics"])] == list(record["metrics"])  # the added ones last
