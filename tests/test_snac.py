"""SNAC: the training pieces (Eqs. 10-12), the numpy critic, artifacts, and the regulator (Eqs. 13-15).

| test | verifies |
|---|---|
| jacobian_* | dX_{k+1}/dX_k of Eq. (12) (autograd, U held) = central differences of Eq. (10) |
| linearise_* | A, B used by pre-training and LQR = the autograd Jacobian at trim |
| numpy_critic_* | the numpy evaluator = the torch network to 1e-6 (scalar and batch paths) |
| costate_near_origin_* | critic = LQR costate P X within 2% on \\|X\\|_inf <= 0.01 |
| optimal_control_* | Eq. (14) against explicit matrices |
| artifact_* | refusal of corrupt / mismatched artifacts, each with its reason; keys change with data |
| tiny_training_* | seeded training is bit-identical when rerun in one process; round trip through the CLI writer |
| train_cli_* | reuse, --force, and failures (bad data, no convergence) that write nothing |
| snac_flies_* (fast) | registered controller regulates toward trim over 5 s |
| table3_* (slow) | Table 3 from the four initial conditions: Eq. 13 below LQR; Jperf vs the paper |
| random_states_* (slow) | 200 states in \\|X\\|_inf <= 1 return to trim, Eq. 13 <= 1.01 x LQR |
| retrained_* (nightly) | default training here gives the shipped critic's costates and costs within stated tolerances |
"""
from __future__ import annotations

import hashlib
import io
import itertools
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

import harness.cli.train
from aircraft_models.affine import linearise
from aircraft_models.aircraft import load_aircraft
from aircraft_models.analytic import AnalyticPlant
from controllers import registry, snac
from controllers import snac_training as st
from harness.cli.main import main
from harness.loop.simulate import ReferenceSchedule, simulate
from harness.run import controller_model, controller_settings, score

from .conftest import scenario_for, table3_initial

#: training settings small enough for the fast tests (plumbing, not quality)
TINY = snac.SNACSettings(dt_s=0.05, stage_step=0.5, samples_per_stage=64, holdout_samples=32, target_steps=20,
                         max_iterations=4, tolerance=1.0, fit_iterations=15, pretrain_iterations=60,
                         pretrain_tolerance=0.2)
PAPER_SNAC_JPERF = {1: 2.443e4, 2: 9.2e4, 3: 2.383e4, 4: 1e4}


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch):
    """Every test sees an empty user cache (only the shipped artifacts), and a fresh critic cache."""
    monkeypatch.setenv(snac.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(snac, "_CRITICS", {})


def _shipped_json(c182) -> Path:
    return snac.SHIPPED_DIR / f"{snac.artifact_key(c182, snac.SNACSettings())}.json"


@pytest.fixture(scope="session")
def critic(c182):
    """The shipped cessna182 critic, read directly (module fixtures run before the cache isolation)."""
    return snac.read_artifact(_shipped_json(c182), c182, snac.SNACSettings())


# -- Eqs. (10)-(12) ------------------------------------------------------------------------

def test_jacobian_matches_finite_differences(c182_model):
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (40, 4)) * np.array([1, 1, 8, 1])  # x3 well outside the box, as in flight
    U = rng.uniform(-1, 1, (40, 2))
    dt, h = 0.01, 1e-6
    J = st.step_jacobian(c182_model, torch.as_tensor(X), torch.as_tensor(U), dt).numpy()
    A_fd = np.empty_like(J)  # d(F + G U)/dX: Eq. (10)'s Jacobian is I + dt times this
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        A_fd[:, :, j] = (c182_model.xdot(X + e, U) - c182_model.xdot(X - e, U)) / (2 * h)
    A_ad = (J - np.eye(4)) / dt
    assert np.abs(A_ad - A_fd).max() <= 1e-6 * np.abs(A_fd).max()


def test_step_is_eq10(c182_model):
    X, U = np.array([[0.3, -0.2, 2.0, 0.5]]), np.array([[0.1, -0.4]])
    Xn = st.step(c182_model, torch.as_tensor(X), torch.as_tensor(U), 0.01).numpy()
    assert np.allclose(Xn, X + 0.01 * c182_model.xdot(X, U), rtol=0, atol=1e-14)


def test_linearise_matches_autograd_at_trim(c182_model):
    A, B = linearise(c182_model)
    J = st.step_jacobian(c182_model, torch.zeros(1, 4, dtype=st.DTYPE), torch.zeros(1, 2, dtype=st.DTYPE), 1.0)
    assert np.abs(J[0].numpy() - np.eye(4) - A).max() <= 1e-7 * np.abs(A).max()
    _, G = c182_model.fg(0.0, 0.0, 0.0, 0.0)
    assert np.array_equal(B, np.array(G))


# -- the numpy critic -------------------------------------------------------------------------

def test_numpy_critic_matches_torch(critic, c182):
    weights = dict(np.load(_shipped_json(c182).with_suffix(".npz")))
    net = st.CriticNet.from_weights(weights, critic.settings.hidden_layers)
    X = np.random.default_rng(0).uniform(-2, 2, (500, 4)) * np.array([1, 1, 10, 1])
    with torch.no_grad():
        ref = net(torch.as_tensor(X)).numpy()
    tol = 1e-6 * np.abs(ref).max(axis=0)
    assert np.all(np.abs(critic.costate_batch(X) - ref) <= tol)
    scalar = np.array([critic.costate(*x) for x in X])
    assert np.all(np.abs(scalar - ref) <= tol)


def test_compiled_critic_is_the_fused_network(critic):
    """critic_kernel (four subnetworks in lockstep, its own tanh) against the fused network in numpy
    (costate_batch: matrix products and numpy's tanh), to round-off over the trained domain and beyond."""
    X = np.random.default_rng(2).uniform(-2, 2, (300, 4)) * np.array([1, 1, 10, 1])
    ref = critic.costate_batch(X)
    scalar = np.array([critic.costate(*x) for x in X])
    assert np.all(np.abs(scalar - ref) <= 1e-12 * np.maximum(1.0, np.abs(ref).max(axis=0)))


def test_critic_tanh_is_tanh_to_round_off():
    """The critic's activation (no library call, so that the compiler vectorises a layer): within 4e-16 of
    numpy's tanh, exactly +-1 beyond |a| = 20 and at infinity, NaN for NaN."""
    a = np.concatenate([np.linspace(-22.0, 22.0, 20001), [0.0, -0.0, 1e-300, -1e-17, 19.06, -18.4]])
    got = np.array([snac._tanh(v) for v in a])
    assert np.abs(got - np.tanh(a)).max() <= 4e-16
    assert [snac._tanh(v) for v in (20.5, -20.5, 1e300, -1e300, math.inf, -math.inf)] == [1, -1, 1, -1, 1, -1]
    assert math.isnan(snac._tanh(math.nan))


def test_critic_is_zero_at_trim(critic):
    assert max(abs(v) for v in critic.costate(0.0, 0.0, 0.0, 0.0)) < 1e-12
    assert isinstance(critic.costate(0.1, 0.2, 0.3, 0.4), tuple)
    assert (critic.qc, critic.rc, critic.dt) == ((2.5, 0.0, 0.0, 2.5), (2.5, 2.5), 0.01)


def test_costate_near_origin_matches_lqr(critic, c182_model):
    """Metric: per costate, max |lambda_i - (P X)_i| / max |(P X)_i| over 2000 uniform states of
    |X|_inf <= 0.01, P the continuous ARE of the linearised model. Tolerance 2%; the discrete
    problem's own linear fixed point differs from P by O(dt), up to 1% (lambda_2) at dt = 0.01 s."""
    A, B = linearise(c182_model)
    P = snac.lqr_costate_matrix(A, B, critic.qc, critic.rc)
    X = np.random.default_rng(1).uniform(-0.01, 0.01, (2000, 4))
    lam, lqr = critic.costate_batch(X), X @ P.T
    err = np.abs(lam - lqr).max(axis=0) / np.abs(lqr).max(axis=0)
    assert err.max() <= 0.02, f"relative error per costate {err}"


def test_optimal_control_is_eq14(critic, c182_model):
    x = (0.4, -0.3, 2.0, 0.6)
    _, G = c182_model.fg(*x)
    lam = np.array(critic.costate(*x))
    expected = -np.linalg.solve(np.diag(critic.rc), np.array(G).T @ lam)
    assert np.allclose(snac.optimal_control(critic, c182_model, x), expected, rtol=1e-12, atol=0)


# -- artifacts -------------------------------------------------------------------------------

def _copy_to_cache(c182) -> Path:
    src = _shipped_json(c182)
    dst = snac.cache_dir()
    dst.mkdir(parents=True)
    shutil.copy(src, dst / src.name)
    shutil.copy(src.with_suffix(".npz"), dst / src.with_suffix(".npz").name)
    return dst / src.name


def test_artifact_shipped_for_cessna182_verifies(c182, c182_model):
    critic = snac.load_critic(c182, c182_model)
    assert critic.metadata["converged"] is True
    assert critic.metadata["aircraft_hash"] == c182.content_hash()


def test_artifact_corrupt_weights_refused(c182):
    path = _copy_to_cache(c182)
    npz = path.with_suffix(".npz")
    blob = bytearray(npz.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    npz.write_bytes(bytes(blob))
    with pytest.raises(snac.CriticArtifactError, match="checksum"):
        snac.load_critic(c182)  # the cache copy is found first and refused, not skipped


def test_artifact_truncated_metadata_refused(c182):
    path = _copy_to_cache(c182)
    path.write_text(path.read_text()[:100])
    with pytest.raises(snac.CriticArtifactError, match="unreadable metadata"):
        snac.load_critic(c182)


def test_artifact_mismatched_aircraft_hash_refused(c182):
    path = _copy_to_cache(c182)
    doc = json.loads(path.read_text())
    doc["aircraft_hash"] = "0" * 16
    path.write_text(json.dumps(doc))
    with pytest.raises(snac.CriticArtifactError, match="aircraft data hash"):
        snac.load_critic(c182)


def test_artifact_wrong_shapes_refused(c182):
    path = _copy_to_cache(c182)
    weights = dict(np.load(path.with_suffix(".npz")))
    weights["W1"] = weights["W1"][:, :, :5]
    buf = io.BytesIO()
    np.savez(buf, **weights)
    path.with_suffix(".npz").write_bytes(buf.getvalue())
    doc = json.loads(path.read_text())
    doc["weights_sha256"] = hashlib.sha256(buf.getvalue()).hexdigest()  # a consistent but wrong file
    path.write_text(json.dumps(doc))
    with pytest.raises(snac.CriticArtifactError, match="shape"):
        snac.load_critic(c182)


def test_artifact_changed_aircraft_needs_training(c182):
    changed = c182.with_aero(CD0=0.03)
    assert snac.artifact_key(changed, snac.SNACSettings()) != snac.artifact_key(c182, snac.SNACSettings())
    with pytest.raises(snac.CriticNotFoundError, match="harness train --aircraft cessna182"):
        snac.load_critic(changed)


def test_artifact_key_changes_with_settings(c182):
    assert snac.artifact_key(c182, snac.SNACSettings(seed=1)) != snac.artifact_key(c182, snac.SNACSettings())
    with pytest.raises(snac.CriticNotFoundError):
        snac.load_critic(c182, settings=snac.SNACSettings(seed=1))


@pytest.mark.parametrize("key", ["normalisation", "trim", "model_fingerprint", "converged", "weights_sha256"])
def test_artifact_missing_metadata_key_refused(c182, key):
    """A missing key is a refused artifact, never a skipped check."""
    path = _copy_to_cache(c182)
    doc = json.loads(path.read_text())
    del doc[key]
    path.write_text(json.dumps(doc))
    with pytest.raises(snac.CriticArtifactError, match=f"lacks {key}"):
        snac.load_critic(c182)


def test_artifact_refused_after_a_model_code_change(c182, monkeypatch):
    """The shipped critic is refused once the code of Eqs. (6)-(7) or (10)-(12) changes."""
    monkeypatch.setattr(snac, "model_fingerprint", lambda: "0123456789abcdef")
    with pytest.raises(snac.CriticArtifactError, match="model code changed"):
        snac.load_critic(c182)


def test_fingerprint_follows_the_code_not_the_comments(tmp_path, monkeypatch):
    """Changing a term of F(X) in affine.py changes the fingerprint; rewording a comment or a docstring,
    or re-indenting, does not."""
    src = snac._ROOT / "aircraft_models" / "affine.py"
    text = src.read_text()
    base = snac._code_text(src, ())
    commented = tmp_path / "commented.py"
    commented.write_text(text.replace('"""', '"""Reworded. ', 1).replace("# ", "# reworded: ", 1) + "\n# trailing\n")
    assert snac._code_text(commented, ()) == base
    assert "g * cos(th)" in text
    edited = tmp_path / "edited.py"
    edited.write_text(text.replace("g * cos(th)", "g * sin(th)", 1))
    assert snac._code_text(edited, ()) != base
    monkeypatch.setattr(snac, "_ROOT", tmp_path)
    (tmp_path / "aircraft_models").mkdir()
    (tmp_path / "controllers").mkdir()
    for rel, _ in snac.FINGERPRINT_SOURCES:
        shutil.copy(Path(__file__).parents[1] / rel, tmp_path / rel)
    snac.model_fingerprint.cache_clear()
    try:
        same = snac.model_fingerprint()
        (tmp_path / "aircraft_models" / "affine.py").write_text(edited.read_text())
        snac.model_fingerprint.cache_clear()
        assert snac.model_fingerprint() != same
    finally:
        snac.model_fingerprint.cache_clear()


def test_artifact_other_trim_refused(c182):
    with pytest.raises(snac.CriticArtifactError, match="trim"):
        snac.load_critic(c182, controller_model(c182, 180.0, 1000.0))


def test_settings_are_frozen_and_validated():
    with pytest.raises(ValueError):
        snac.SNACSettings(rc=(2.5, 0.0))
    with pytest.raises(ValueError):
        snac.SNACSettings(colour="red")
    assert snac.SNACSettings().stages == tuple(round(0.05 * i, 12) for i in range(1, 21))


# -- training --------------------------------------------------------------------------------

@pytest.mark.slow
def test_tiny_training_is_deterministic(c182):
    before = (torch.get_num_threads(), torch.are_deterministic_algorithms_enabled())
    a, b = st.train_critic(c182, TINY), st.train_critic(c182, TINY)
    assert a.weights.keys() == b.weights.keys()
    assert all(np.array_equal(a.weights[k], b.weights[k]) for k in a.weights)
    assert (torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()) == before  # restored
    net = st.CriticNet.from_weights(a.weights, TINY.hidden_layers)
    X = np.random.default_rng(5).uniform(-1, 1, (50, 4))
    with torch.no_grad():
        ref = net(torch.as_tensor(X)).numpy()
    assert np.allclose(snac.Critic(a.weights, TINY).costate_batch(X), ref, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_training_without_convergence_raises(c182):
    with pytest.raises(st.TrainingError, match="did not converge"):
        st.train_critic(c182, TINY.model_copy(update={"max_iterations": 1}))


def _bad_aircraft(tmp_path) -> Path:
    src = Path(snac.__file__).parents[1] / "aircraft_models" / "data" / "cessna182.yaml"
    text = src.read_text().replace("thrust_max_lbf: 500.0", "thrust_max_lbf: 100.0")  # cannot trim
    path = tmp_path / "weak.yaml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_train_cli_bad_aircraft_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["train", "--aircraft", str(_bad_aircraft(tmp_path)), "--out-cache", str(out)]) == 2
    assert "nothing written" in capsys.readouterr().err
    assert not out.exists() or not any(out.rglob("*"))


def test_train_cli_reuses_the_shipped_artifact(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["train", "--aircraft", "cessna182", "--out-cache", str(out)]) == 0
    assert "reusing" in capsys.readouterr().out
    assert not out.exists()


@pytest.mark.slow
def test_train_cli_writes_reuses_and_forces(tmp_path, capsys, monkeypatch, c182):
    monkeypatch.setattr(harness.cli.train, "critic_settings", lambda aircraft: TINY)
    out = tmp_path / "out"
    assert main(["train", "--aircraft", "cessna182", "--out-cache", str(out)]) == 0
    files = sorted(p.name for p in (out / "snac").iterdir())
    key = snac.artifact_key(c182, TINY)
    assert files == [f"{key}.json", f"{key}.npz"]  # no temporary files left
    critic = snac.read_artifact(out / "snac" / f"{key}.json", c182, TINY)
    assert critic.metadata["versions"]["torch"] == torch.__version__
    assert main(["train", "--aircraft", "cessna182", "--out-cache", str(out)]) == 0
    assert "reusing" in capsys.readouterr().out
    assert main(["train", "--aircraft", "cessna182", "--out-cache", str(out), "--force"]) == 0
    assert "trained" in capsys.readouterr().out
    assert main(["train", "--aircraft", "cessna182", "--out-cache", str(out), "--seed", "1"]) == 0
    assert len(list((out / "snac").glob("*.json"))) == 2  # another seed is another artifact


@pytest.mark.slow
def test_train_cli_no_convergence_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(harness.cli.train, "critic_settings",
                        lambda aircraft: TINY.model_copy(update={"max_iterations": 1}))
    out = tmp_path / "out"
    assert main(["train", "--aircraft", "cessna182", "--out-cache", str(out), "--force"]) == 2
    assert "did not converge" in capsys.readouterr().err
    assert not out.exists() or not any(out.rglob("*"))


# -- the regulator in closed loop ---------------------------------------------------------------

def _settings(c182):
    return controller_settings(scenario_for("snac"), c182)


def _fly(c182, model, trim, x0, controller, duration=45.0):
    res = simulate(AnalyticPlant(c182), controller, model, trim, x0, ReferenceSchedule(trim), duration, 0.01)
    score(res, trim, model)
    return res


def test_snac_flies_toward_trim(c182, c182_model, c182_trim):
    ctrl = registry.build("snac", _settings(c182))
    res = _fly(c182, c182_model, c182_trim, table3_initial(c182_trim, 1), ctrl, duration=5.0)
    assert res.status == "ok"
    dU = res.channels["U_fps"] - c182_trim.state.U
    assert abs(dU[-1]) < 0.8 * abs(dU[0])
    assert set(res.telemetry) == {"lambda1", "lambda2", "lambda3", "lambda4"}
    with pytest.raises(ValueError, match="no adaptive variant"):
        registry.build("snac+abc", _settings(c182))


@pytest.fixture(scope="session")
def table3(c182, c182_model, c182_trim, critic):
    """(status, Jperf, Eq. 13) of SNAC and LQR from each Table 3 initial condition, 45 s."""
    out = {}
    for row in (1, 2, 3, 4):
        x0 = table3_initial(c182_trim, row)
        runs = {"snac": _fly(c182, c182_model, c182_trim, x0, snac.SNACController(critic)),
                "lqr": _fly(c182, c182_model, c182_trim, x0, snac.LQRController())}
        out[row] = {name: (r.status, r.info["jperf"], r.info["j_normalised"]) for name, r in runs.items()}
    return out


@pytest.mark.slow
@pytest.mark.parametrize("row", [1, 2, 3, 4])
def test_table3_snac_is_the_better_regulator(table3, row):
    """SNAC minimises Eq. (13): on the nonlinear plant (with the actuators it ignores) its Eq. 13
    cost is below the LQR controller's from every Table 3 initial condition."""
    (s_snac, _, j_snac), (s_lqr, _, j_lqr) = table3[row]["snac"], table3[row]["lqr"]
    assert s_snac == s_lqr == "ok"
    assert j_snac < j_lqr, f"row {row}: SNAC Eq. 13 {j_snac:.5g} >= LQR {j_lqr:.5g}"


@pytest.mark.slow
@pytest.mark.parametrize("row", [
    pytest.param(1, marks=pytest.mark.xfail(strict=True, reason="measured 2.24e4, -8% of the paper; docs/snac.md")),
    pytest.param(2, marks=pytest.mark.xfail(strict=True, reason="measured 1.04e5, +13% of the paper; docs/snac.md")),
    pytest.param(3, marks=pytest.mark.xfail(strict=True, reason="measured 2.22e4, -7% of the paper; docs/snac.md")),
])
def test_table3_jperf_within_5_percent_of_paper(table3, row):
    """The paper's SNAC column, rows 1-3 (row 4's printed 1e4 is likely a misprint, NOTES.md).
    Not achieved: strict xfail, so that a change that reaches it is noticed."""
    _, jp, _ = table3[row]["snac"]
    assert jp == pytest.approx(PAPER_SNAC_JPERF[row], rel=0.05)


#: the random states' draw, flown in this many parts (each a test of its own, so that pytest-xdist spreads them)
RANDOM_STATES, RANDOM_PARTS = 200, 4


@pytest.mark.slow
@pytest.mark.parametrize("part", range(RANDOM_PARTS))
def test_random_states_return_to_trim_no_worse_than_lqr(c182, c182_model, c182_trim, part):
    """200 uniform states of |X|_inf <= 1 (one draw, flown in RANDOM_PARTS parts). Returned to trim: run 'ok'
    and |X(45 s)|_inf <= 0.01. Eq. 13 (normalised, over the 45 s run) at most 1% above LQR's on the same
    nonlinear plant."""
    X0 = np.random.default_rng(2024).uniform(-1.0, 1.0, (RANDOM_STATES, 4))
    worst = -math.inf
    for x in np.array_split(X0, RANDOM_PARTS)[part]:
        s0 = c182_model.norm.state_to_physical(x)
        r_snac = _fly(c182, c182_model, c182_trim, s0, registry.build("snac", _settings(c182)))
        r_lqr = _fly(c182, c182_model, c182_trim, s0, registry.build("lqr", _settings(c182)))
        c = r_snac.channels
        xf = c182_model.norm.state_to_normalised(
            (c["U_fps"][-1], c["W_fps"][-1], math.radians(c["Q_dps"][-1]), math.radians(c["theta_deg"][-1])))
        assert r_snac.status == "ok" and np.abs(xf).max() <= 0.01, f"X0 = {x}: {r_snac.status}, X(45 s) = {xf}"
        ratio = r_snac.info["j_normalised"] / r_lqr.info["j_normalised"]
        worst = max(worst, ratio)
        assert ratio <= 1.01, f"X0 = {x}: SNAC Eq. 13 cost {ratio:.4f} x LQR"
    print(f"worst SNAC/LQR Eq. 13 ratio over part {part} of the 200 states: {worst:.4f}")


#: what a retrain promises on any machine, against the shipped critic (docs/snac.md, "Determinism"):
#: per costate, max over a 5^4 grid of |X|_inf <= 1 of |lambda - lambda_shipped| / max |lambda_shipped|
COSTATE_TOL = 0.10
#: SNAC's Jperf (Eq. 42) from each Table 3 initial condition, relative to the shipped critic's
JPERF_RTOL = 0.03


@pytest.mark.slow
@pytest.mark.nightly  # a minute of training alone (docs/snac.md): the nightly workflow runs it
def test_retrained_critic_agrees_with_the_shipped_one(c182, c182_model, c182_trim, critic):
    """Weights are not comparable across machines (CPU kernels change the rounding, training amplifies
    it: 1-7% relative norm between this machine and the one that trained the shipped critic), but what
    the critic computes is: its costates on a state grid and the cost of the closed loop it flies."""
    trained = st.train_critic(c182, snac.SNACSettings())
    assert trained.metadata["converged"] is True
    retrained = snac.Critic(trained.weights, snac.SNACSettings(), dict(trained.metadata))
    grid = np.array(list(itertools.product(np.linspace(-1.0, 1.0, 5), repeat=4)))
    ref = critic.costate_batch(grid)
    dev = np.abs(retrained.costate_batch(grid) - ref).max(axis=0) / np.abs(ref).max(axis=0)
    assert np.all(dev <= COSTATE_TOL), f"costate deviation per component {dev} > {COSTATE_TOL}"
    for row in (1, 2, 3, 4):
        x0 = table3_initial(c182_trim, row)
        j_new = _fly(c182, c182_model, c182_trim, x0, snac.SNACController(retrained)).info["jperf"]
        j_ref = _fly(c182, c182_model, c182_trim, x0, snac.SNACController(critic)).info["jperf"]
        assert j_new == pytest.approx(j_ref, rel=JPERF_RTOL), f"row {row}"


def test_train_cli_unwritable_cache_refused_before_training(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(st, "train_critic", lambda *a, **k: pytest.fail("trained although the cache is unwritable"))
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["train", "--aircraft", "cessna182", "--force", "--out-cache", str(blocker / "x")]) == 2
    assert "nothing trained" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["file"]


@pytest.mark.slow
def test_controller_table_has_no_import_cycle():
    """The registry is a table: importing it imports no controller, and no controller imports it."""
    import subprocess
    import sys

    code = ("import sys, controllers.registry as r; assert 'controllers.snac' not in sys.modules; "
            "assert 'controllers.ndi' not in sys.modules; import controllers.snac, controllers.snac_ndi, "
            "controllers.ndi")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[1])
    for mod in ("snac", "snac_ndi", "ndi"):
        src = (Path(__file__).parents[1] / "controllers" / f"{mod}.py").read_text()
        assert not re.search(r"^\s*(from \S*\s+)?import\s+.*registry|from \S*registry import", src, re.M), mod


def test_an_entry_point_adds_a_controller(monkeypatch):
    """Another package's entry point (group snac_ndi_harness.controllers) is built like a built-in."""
    import importlib.metadata as md

    def factory(settings, adaptation, label):
        return snac.LQRController(name=label)

    ep = md.EntryPoint("my_lqr", "x:y", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(md.EntryPoint, "load", lambda self: registry.ControllerEntry(factory, adaptive=False))
    monkeypatch.setattr(md, "entry_points", lambda group: [ep] if group == registry.ENTRY_POINT_GROUP else [])
    registry._table.cache_clear()
    try:
        settings = controller_settings(scenario_for("lqr"), load_aircraft("cessna182"))
        assert registry.build("my_lqr", settings).name == "my_lqr"
        with pytest.raises(ValueError, match="no adaptive variant"):
            registry.parse("my_lqr+abc")
    finally:
        registry._table.cache_clear()
