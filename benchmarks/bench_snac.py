"""SNAC figures from one run: training wall time, one online critic evaluation, and the
critic's quality (LQR agreement near trim, Table 3 on the analytic plant against LQR).

    python3 benchmarks/bench_snac.py [--aircraft cessna182] [--skip-training] [--optimum]

Targets: training converges in under 2 min on the 2-core machine; one critic
evaluation (``Critic.costate``, what the closed loop calls every step) under
20 microseconds. Training runs with the default settings on one torch thread
and is compared with the shipped artifact (bit-identical is expected on the
machine and torch version that produced it). ``--optimum`` adds the open-loop
optimum of Eq. (13) on the design model from the Table 3 initial conditions
(about 6 min), to show how far SNAC and LQR are from it. Not collected by pytest.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
import timeit

import numpy as np

from aircraft_models.affine import linearise
from aircraft_models.aircraft import load_aircraft
from aircraft_models.analytic import AnalyticPlant
from aircraft_models.states import LongitudinalState
from controllers import snac
from harness.loop.simulate import ReferenceSchedule, simulate
from harness.run import controller_model, score

#: Table 3 initial offsets from trim (ft/s, ft/s, deg/s, deg) and the paper's SNAC Jperf
TABLE3 = {1: ((12.5, 0.0, 0.0, 0.0), 2.443e4), 2: ((-25.0, 0.0, 0.0, 0.0), 9.2e4),
          3: ((12.5, 0.2 * 4.17, 0.2 * 0.154, 0.2 * 1.49), 2.383e4), 4: ((25.0, 0.0, 0.0, 0.0), 1e4)}


def time_call(fn, number: int = 20000, repeat: int = 7) -> float:
    """Best-of-``repeat`` mean seconds per call (the least disturbed estimate on a shared machine)."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def bench_training(aircraft, shipped: snac.Critic | None) -> snac.Critic:
    from controllers.snac_training import train_critic

    t0 = time.perf_counter()
    trained = train_critic(aircraft, snac.SNACSettings())
    wall = time.perf_counter() - t0
    stages = trained.metadata["stages"]
    cycles = sum(s["iterations"] for s in stages)
    print(f"training: {wall:.1f} s wall ({len(stages)} stages, {cycles} target/fit cycles, "
          f"last-stage estimated error {stages[-1]['estimated_error']:.1e}, target < 120 s)")
    if shipped is not None:
        key = shipped.metadata["key"]
        with np.load(snac.SHIPPED_DIR / f"{key}.npz") as z:
            same = all(np.array_equal(trained.weights[k], z[k]) for k in z.files)
        print(f"  bit-identical to the shipped artifact {key}: {same}")
    return snac.Critic(trained.weights, trained.settings, trained.metadata)


def bench_evaluation(critic: snac.Critic, model) -> None:
    x = (0.31, -0.22, 2.7, 0.45)
    t_costate = time_call(lambda: critic.costate(*x))
    t_control = time_call(lambda: snac.optimal_control(critic, model, x))
    X = np.random.default_rng(0).uniform(-1, 1, (1000, 4))
    t_batch = time_call(lambda: critic.costate_batch(X), number=200)
    print(f"critic.costate: {t_costate * 1e6:.2f} us per call (target < 20 us)")
    print(f"optimal_control (Eq. 14: critic + G(X)): {t_control * 1e6:.2f} us per call")
    print(f"critic.costate_batch, 1000 states: {t_batch * 1e6:.0f} us ({t_batch * 1e9 / 1000:.0f} ns per state)")


def lqr_agreement(critic: snac.Critic, model) -> None:
    """max |lambda_i - (P X)_i| / max |(P X)_i| on 2000 uniform states of |X|_inf <= c."""
    A, B = linearise(model)
    P = snac.lqr_costate_matrix(A, B, critic.qc, critic.rc)
    for c in (0.01, 0.05, 0.1):
        X = np.random.default_rng(1).uniform(-c, c, (2000, 4))
        lqr = X @ P.T
        err = np.abs(critic.costate_batch(X) - lqr).max(axis=0) / np.abs(lqr).max(axis=0)
        print(f"LQR agreement on |X|_inf <= {c:g}: per costate {np.array2string(100 * err, precision=2)} % "
              f"(test: < 2 % at 0.01)")


def table3(critic: snac.Critic, aircraft, model) -> None:
    """SNAC and LQR flown on the analytic plant (actuators included), 45 s at 0.01 s."""
    trim = model.norm.trim
    s = trim.state
    print("Table 3 (analytic plant, 45 s): Jperf (Eq. 42) and J (Eq. 13, normalised)")
    print("  row  SNAC Jperf  paper     diff    LQR Jperf  SNAC J13  LQR J13   SNAC/LQR J13")
    breakdown = []
    for row, ((dU, dW, dQ, dth), paper) in TABLE3.items():
        x0 = LongitudinalState(s.U + dU, s.W + dW, s.Q + math.radians(dQ), s.theta + math.radians(dth))
        out, parts = [], []
        for ctrl in (snac.SNACController(critic), snac.LQRController(critic.qc, critic.rc)):
            res = simulate(AnalyticPlant(aircraft), ctrl, model, trim, x0, ReferenceSchedule(trim), 45.0, 0.01)
            score(res, trim, model)
            out.append((res.info["jperf"], res.info["j_normalised"]))
            parts.append(_cost_terms(res, trim, model, critic))
        (js, ns), (jl, nl) = out
        print(f"  {row}    {js:9.4g}  {paper:8.4g}  {100 * (js / paper - 1):+6.1f}%  {jl:9.4g}  {ns:8.5g}  {nl:8.5g}"
              f"  {100 * (ns / nl - 1):+.2f}%")
        breakdown.append((row, parts))
    print("  per term, SNAC minus LQR (U, theta, elevator, thrust; W and Q carry no weight):")
    for row, ((jp_s, n_s), (jp_l, n_l)) in breakdown:
        print(f"  {row}    Jperf {np.array2string(jp_s - jp_l, precision=4)}  "
              f"Eq. 13 {np.array2string(n_s - n_l, precision=4)}"
              f"  (thrust share of SNAC Jperf {jp_s[3] / jp_s.sum():.1%})")


def _cost_terms(res, trim, model, critic: snac.Critic) -> tuple[np.ndarray, np.ndarray]:
    """The U, theta, elevator and thrust terms of Eq. (42) (physical) and Eq. (13) (normalised)."""
    from harness.judge.cost import desired_vector

    e = (res.cost_signals() - desired_vector(trim))[:, [0, 3, 4, 5]]
    n = model.norm
    scale = np.array([n.x_scale[0], math.degrees(n.x_scale[3]), math.degrees(n.u_scale[0]), n.u_scale[1]])
    w = np.array([critic.qc[0], critic.qc[3], critic.rc[0], critic.rc[1]])
    jp = np.trapezoid(0.5 * w * e * e, res.t, axis=0)
    return jp, np.trapezoid(0.5 * w * (e / scale) ** 2, res.t, axis=0)


def optimum(critic: snac.Critic, model, iterations: int = 2) -> None:
    """Eq. (13) on the design model (no actuators; RK4, controls held 0.05 s, 45 s) for LQR,
    SNAC, and the open-loop optimum (L-BFGS on the control sequence, started from SNAC's)."""
    import torch

    from controllers.snac_training import DTYPE, _fg

    torch.set_num_threads(1)
    h, n = 0.05, 900
    qc, rc = torch.tensor(critic.qc, dtype=DTYPE), torch.tensor(critic.rc, dtype=DTYPE)
    A, B = linearise(model)
    K = torch.as_tensor(B.T @ snac.lqr_costate_matrix(A, B, critic.qc, critic.rc) / np.array(critic.rc)[:, None])

    def f(x, u):
        F, G = _fg(model, x)
        return F + torch.einsum("nij,nj->ni", G, u)

    def cost(x, controls):
        J, us = 0.0, []
        for k in range(n):
            u = controls(k, x)
            us.append(u)
            J = J + 0.5 * ((x * x * qc).sum(1) + (u * u * rc).sum(1)) * h
            k1 = f(x, u)
            k2 = f(x + h / 2 * k1, u)
            k3 = f(x + h / 2 * k2, u)
            k4 = f(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return J, torch.stack(us, 1)

    x0 = torch.tensor([[0.5, 0, 0, 0], [-1, 0, 0, 0], [0.5, 0.2, 0.2, 0.2], [1, 0, 0, 0]], dtype=DTYPE)
    with torch.no_grad():
        j_lqr, _ = cost(x0, lambda k, x: -(x @ K.T))
        j_snac, u_snac = cost(x0, lambda k, x: torch.tensor([snac.optimal_control(critic, model, xi.tolist())
                                                              for xi in x], dtype=DTYPE))
    U = u_snac.clone().requires_grad_(True)
    opt = torch.optim.LBFGS([U], lr=1, max_iter=20, history_size=30, line_search_fn="strong_wolfe",
                            tolerance_grad=1e-12, tolerance_change=1e-15)

    def closure():
        opt.zero_grad()
        J, _ = cost(x0, lambda k, x: U[:, k])
        J.sum().backward()
        return J.sum()

    for _ in range(iterations):
        opt.step(closure)
    with torch.no_grad():
        j_opt, _ = cost(x0, lambda k, x: U[:, k])
    print("Eq. 13 on the design model, open-loop optimum (L-BFGS, 40 iterations) vs the feedback laws:")
    for row in range(4):
        above = [100 * float(j[row] / j_opt[row] - 1) for j in (j_snac, j_lqr)]
        print(f"  row {row + 1}: optimum {float(j_opt[row]):.6g}, SNAC +{above[0]:.3f} %, LQR +{above[1]:.3f} %")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--aircraft", default="cessna182")
    p.add_argument("--skip-training", action="store_true", help="only time the evaluation")
    p.add_argument("--optimum", action="store_true", help="also the open-loop optimum of Eq. 13 (slow)")
    args = p.parse_args(argv)
    aircraft = load_aircraft(args.aircraft)
    cond = aircraft.design_condition
    model = controller_model(aircraft, cond.airspeed_fps, cond.altitude_ft)
    try:
        critic = snac.load_critic(aircraft, model)
    except snac.CriticNotFoundError:
        critic = None
    if not args.skip_training:
        fresh = bench_training(aircraft, critic)
        critic = critic or fresh
    if critic is None:
        print(f"no trained critic for {aircraft.name}: run `harness train --aircraft {aircraft.name}`")
        return 1
    bench_evaluation(critic, model)
    lqr_agreement(critic, model)
    table3(critic, aircraft, model)
    if args.optimum:
        optimum(critic, model)
    return 0


if __name__ == "__main__":
    sys.exit(main())
