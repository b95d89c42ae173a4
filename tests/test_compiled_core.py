"""The compiled core: the kernels compiled and as plain Python (NUMBA_DISABLE_JIT=1) fly the same
trajectories; the compiled fast loop equals the Python loop; a batch row equals its run flown alone."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aircraft_models.aircraft import load_aircraft
from controllers import compiled
from controllers.snac import SNACController, cached_critic
from harness.api import scenario_with
from harness.loop import fastloop
from harness.run import run_scenario
from harness.scenario import load_scenario

ROOT = Path(__file__).parents[1]
#: relative tolerance (scaled by max(1, |value|)) for runs that must be the same computation
RTOL = 1e-12


def _scenario(duration_s: float = 8.0):
    """engine_fail, short: a velocity step, then a thrust failure, under NDI/SNAC-NDI with both correctors."""
    sc = load_scenario(ROOT / "scenarios" / "engine_fail.yaml")
    return sc.model_copy(update={"duration_s": duration_s})


def _traces(outcome) -> dict[str, np.ndarray]:
    out = {}
    for r in outcome.runs:
        for c, v in {**r.channels, **r.telemetry}.items():
            out[f"{r.controller}/{c}"] = np.asarray(v, float)
    return out


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape, k
        scale = np.maximum(1.0, np.abs(a[k]))
        err = np.nanmax(np.abs(a[k] - b[k]) / scale) if a[k].size else 0.0
        assert err <= RTOL, f"{k}: relative difference {err:.3g}"
        assert np.array_equal(np.isnan(a[k]), np.isnan(b[k])), k


def test_fast_loop_equals_python_loop(monkeypatch):
    sc = _scenario()
    fast = _traces(run_scenario(sc))
    monkeypatch.setenv("HARNESS_FAST_PATH", "0")
    _assert_same(_traces(run_scenario(sc)), fast)


def test_fast_path_taken_for_the_analytic_controllers_with_any_layer(monkeypatch):
    """The analytic NDI/SNAC-NDI runs take the compiled loop, with failures, sensors or atmosphere, and so do
    the regulators (SNAC, LQR); a controller it does not fly (a subclass: it may compute otherwise) takes the
    Python loop."""
    taken = []
    real = fastloop.plan
    monkeypatch.setattr(fastloop, "plan", lambda *a, **k: taken.append(real(*a, **k) is not None) or real(*a, **k))
    run_scenario(_scenario(1.0))
    for name in ("sensor_noise", "turbulence"):
        sc = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        run_scenario(sc.model_copy(update={"duration_s": 1.0}))
    assert taken and all(taken)
    taken.clear()
    run_scenario(_scenario(1.0).model_copy(update={"controllers": ["snac", "lqr"]}))
    assert taken == [True, True]

    class Mine(SNACController):
        pass

    assert compiled.prepare(Mine(cached_critic(load_aircraft("cessna182")))) is None


def _layered(name: str, **update):
    return load_scenario(ROOT / "scenarios" / f"{name}.yaml").model_copy(update={"duration_s": 8.0, **update})


@pytest.mark.slow
@pytest.mark.parametrize("case", ["sensor_noise", "turbulence", "everything"])
def test_fast_loop_equals_python_loop_with_sensors_and_atmosphere(monkeypatch, case):
    """The layer inside the compiled loop: sensors (noise, bias, delay, quantum, onset), air data in
    wind, steady wind, a gust and Dryden turbulence, with failures and SNAC-NDI: the Python loop's run."""
    if case == "everything":
        noisy, windy, failing = _layered("sensor_noise"), _layered("turbulence"), _scenario()
        sc = failing.model_copy(update={"sensors": noisy.sensors, "atmosphere": windy.atmosphere, "seed": 7})
    else:
        sc = _layered(case, controllers=["ndi", "ndi+abc", "snac_ndi+abc", "snac_ndi_sensed+abc_desired"])
    fast = _traces(run_scenario(sc))
    assert any("sensed" in k for k in fast) or any("wind" in k for k in fast)
    monkeypatch.setenv("HARNESS_FAST_PATH", "0")
    _assert_same(_traces(run_scenario(sc)), fast)


def _plans_taken(monkeypatch) -> list[bool]:
    """Whether each run from now on took the compiled loop (fastloop.plan gave a plan), in order."""
    taken: list[bool] = []
    real = fastloop.plan

    def plan(*a, **k):
        p = real(*a, **k)
        taken.append(p is not None)
        return p

    monkeypatch.setattr(fastloop, "plan", plan)
    return taken


@pytest.mark.parametrize("case", ["plain", "everything"])
def test_fast_loop_equals_python_loop_for_the_regulators(monkeypatch, case):
    """The SNAC regulator (Eq. 14) and the LQR baseline in the compiled loop, from Table 3's row 3 (every state
    off trim): the Python loop's runs; with noisy sensors, wind and turbulence, a thrust loss, an elevator
    offset and an Iyy estimate error (SNAC's G changes mid-run, LQR's gain stays as designed)."""
    sc = load_scenario(ROOT / "scenarios" / "table3_row3.yaml")
    changes: dict = {"duration_s": 8.0, "controllers": ["snac", "lqr"]}
    if case == "everything":
        changes.update(sensors=[x.model_dump() for x in _layered("sensor_noise").sensors],
                       atmosphere=_layered("turbulence").atmosphere.model_dump(), seed=7,
                       failures=[{"kind": "thrust_scale", "factor": 0.7, "after_s": 2.0},
                                 {"kind": "iyy_estimate", "factor": 0.7, "after_s": 3.0},
                                 {"kind": "elevator_offset", "offset_deg": 0.5, "after_s": 4.0}])
    sc = scenario_with(sc, **changes)
    taken = _plans_taken(monkeypatch)
    outcome = run_scenario(sc)
    assert taken == [True, True] and [r.status for r in outcome.runs] == ["ok", "ok"]
    fast = _traces(outcome)
    assert np.abs(fast["snac/lambda1"]).max() > 0.0 and not any(k.startswith("lqr/lambda") for k in fast)
    monkeypatch.setenv("HARNESS_FAST_PATH", "0")
    _assert_same(_traces(run_scenario(sc)), fast)


def test_fast_loop_equals_python_loop_for_every_corrector(monkeypatch):
    """Issue 23's offset case with a second offset and a Cm_alpha shift (the corrector's elevator model and
    its weights busy): the compiled loop takes every corrector and flies the Python loop's run."""
    sc = load_scenario(ROOT / "tests" / "data" / "elevator_offset_steps.yaml")
    more = [{"kind": "elevator_offset", "offset_deg": 0.5, "after_s": 5.0},
            {"kind": "cm_alpha_true", "factor": 0.6, "after_s": 3.0}]
    sc = scenario_with(sc, duration_s=16.0, failures=[*(f.model_dump() for f in sc.failures), *more],
                       controllers=["ndi+abc", "snac_ndi+abc", "ndi+abc_achieved", "snac_ndi_sensed+abc"])
    taken = _plans_taken(monkeypatch)
    fast = _traces(run_scenario(sc))
    assert taken == [True] * 4
    assert np.abs(fast["ndi+abc/abc_w_pitch"]).max() > 1.0  # the offset is learnt
    monkeypatch.setenv("HARNESS_FAST_PATH", "0")
    _assert_same(_traces(run_scenario(sc)), fast)


@pytest.mark.slow
def test_jit_disabled_flies_the_same_trajectories(tmp_path):
    """One implementation: the kernels run as plain Python give the compiled trajectories.

    Not asserted bit-identical: compiled code calls libm through LLVM and may differ from CPython's
    math in the last bit of a transcendental; over these runs that stays below RTOL."""
    out = tmp_path / "plain.npz"
    code = ("import sys, numpy as np; sys.path.insert(0, sys.argv[2]); from tests.test_compiled_core import "
            "_scenario, _traces; from harness.run import run_scenario; "
            "np.savez(sys.argv[1], **_traces(run_scenario(_scenario(3.0))))")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=str(ROOT))
    subprocess.run([sys.executable, "-c", code, str(out), str(ROOT)], check=True, env=env, cwd=ROOT, timeout=600)
    with np.load(out) as plain:
        _assert_same(dict(plain), _traces(run_scenario(_scenario(3.0))))


def test_batch_rows_equal_runs_flown_alone():
    """fly_batch steps several runs (different failures and commands) together over the cores."""
    from aircraft_models.failures import ThrustScale
    from harness import run as run_mod

    sc = _scenario(4.0)
    plans, singles = [], []
    for i, factor in enumerate((1.0, 0.5, 0.8)):
        s = sc.model_copy(update={"failures": [ThrustScale(kind="thrust_scale", factor=factor, after_s=1.0 + i)],
                                  "controllers": ["snac_ndi+abc"]})
        captured = []
        real = fastloop.plan

        def spy(*a, **k):
            p = real(*a, **k)  # noqa: B023  (called within this iteration)
            captured.append(p)  # noqa: B023
            return p

        fastloop.plan = spy
        try:
            outcome = run_mod.run_scenario(s)
        finally:
            fastloop.plan = real
        plans.append(captured[0])
        singles.append(fastloop.fly(captured[0]))
        assert outcome.runs[0].status == "ok"
    batch = fastloop.fly_batch(plans)
    for one, row in zip(singles, batch):
        assert row[2:] == one[2:]
        _assert_same({"log": row[0], "tel": row[1]}, {"log": one[0], "tel": one[1]})


def test_threads_stepping_together_give_each_run_flown_alone():
    """harness.loop.fastloop.batched (the campaign executor's batch): runs of several threads fly as one
    compiled batch, each run as it flies alone."""
    from aircraft_models.failures import ThrustScale

    scs = [_scenario(3.0).model_copy(update={"failures": [ThrustScale(kind="thrust_scale", factor=f, after_s=1.0)]})
           for f in (1.0, 0.6, 0.8)]
    alone = [_traces(run_scenario(s)) for s in scs]
    seen = []
    real = fastloop.BatchCollector._maybe_fly

    def spy(self):
        real(self)
        seen.extend(self.batches)

    fastloop.BatchCollector._maybe_fly = spy
    try:
        together = fastloop.batched(scs, lambda s: _traces(run_scenario(s)))
    finally:
        fastloop.BatchCollector._maybe_fly = real
    assert max(seen) == 3  # all three samples' runs stepped in one batch
    for a, b in zip(alone, together):
        _assert_same(a, b)
