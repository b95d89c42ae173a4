"""Why SNAC-NDI's gains move so little on the c172p (issue 23 item 3): the evidence, per aircraft.

For each aircraft's controllers' model at its design trim and its shipped critic, prints

- the linearised SNAC closed loop (A - B K, K = Rc^-1 B^T dlambda/dX at trim): its modes, and the LQR's;
- the open-loop short-period / phugoid modes (A);
- the gains SNAC-NDI's reference model asks for on a command (``commanded`` reading, Eqs. 29/32 with
  the scenario defaults r1 10, r2 1, clip 0.5 per step, floors 0.1/0.5/1) after a +10 ft/s speed step and a
  +2 deg pitch step: the largest ku, kq, ktheta over 10 s, and the instantaneous ratios the gains chase,
  -y1'/y1 (ku), and the least-squares (kq, ktheta) of y2'' = -kq x3 - ktheta y2 over the model's trajectory.

No plant is flown: the gains depend only on the command and the reference model (step 3 as written).

    python benchmarks/snac_c172p_gains.py [--aircraft cessna182 c172p] [--dU 10] [--dtheta 2]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from aircraft_models.affine import linearise  # noqa: E402  (after the sys.path entry above)
from aircraft_models.aircraft import load_aircraft  # noqa: E402
from controllers.base import QC_PAPER, RC_PAPER, Gains, Reference  # noqa: E402
from controllers.ndi import NDIInversion  # noqa: E402
from controllers.snac import cached_critic, lqr_costate_matrix  # noqa: E402
from controllers.snac_ndi import SNACNDIController  # noqa: E402
from harness.assembly import controller_model  # noqa: E402
from harness.campaign.runner import load_campaign  # noqa: E402
from harness.judge.cost import jperf  # noqa: E402
from harness.run import model_aircraft, reference_schedule, run_scenario, tracking_desired  # noqa: E402


def critic_gain(critic, h: float = 1e-5) -> np.ndarray:
    """dlambda/dX at trim by central differences (the critic's linear part)."""
    J = np.empty((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        J[:, j] = (np.array(critic.costate(*e)) - np.array(critic.costate(*(-e)))) / (2 * h)
    return J


def modes(M: np.ndarray) -> str:
    ev = np.linalg.eigvals(M)
    ev = ev[np.argsort(-ev.real)]
    return ", ".join(f"{z.real:+.3f}{z.imag:+.3f}j" for z in ev if z.imag >= 0)


def gain_history(ctrl: SNACNDIController, model, ref: Reference, seconds: float, dt: float = 0.01):
    """The gains over ``seconds`` after ``ref`` is commanded, the aircraft at trim."""
    n = model.norm
    trim = n.trim.state
    x = tuple(0.0 for _ in range(4))
    e1 = (trim.U - ref.U) / n.x_scale[0]
    e2 = (trim.theta - ref.theta) / n.x_scale[3]
    ctrl._ref = Reference(trim.U, trim.theta)  # the run so far held the trim: the command is new
    return np.array([ctrl.current_gains(k * dt, x, e1, e2, ref, dt) for k in range(int(round(seconds / dt)))])


def reference_trajectory(ctrl: SNACNDIController, x0, seconds: float,
                         dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """The reference model (SNAC on Eq. 7, RK2 as the controller advances it) from ``x0``: states and rates."""
    xs, ds = [], []
    xm = list(x0)
    for _ in range(int(round(seconds / dt))):
        d = ctrl._snac_rates(xm)
        xs.append(list(xm))
        ds.append(list(d))
        xm = [a + dt * b for a, b in zip(xm, ctrl._snac_rates([a + 0.5 * dt * b for a, b in zip(xm, d)]))]
    return np.array(xs), np.array(ds)


CHANNELS = ("U", "W", "Q", "theta", "elevator", "thrust")


def tracking_split(run, segments) -> np.ndarray:
    """Eq. 42 against the command in force (``jperf_tracking``), one term per signal of :data:`CHANNELS`."""
    t, sig = run.t, run.cost_signals()
    out = np.zeros(6)
    ends = [s[0] for s in segments[1:]] + [math.inf]
    for (t0, point), t1 in zip(segments, ends):
        i0, i1 = np.searchsorted(t, t0 - 1e-9, "left"), np.searchsorted(t, t1 + 1e-9, "right")
        if i1 - i0 < 2:
            continue
        for j in range(6):
            w = np.zeros(6)
            w[j] = (*QC_PAPER, *RC_PAPER)[j]
            out[j] += jperf(t[i0:i1], sig[i0:i1], point, tuple(w[:4]), tuple(w[4:]))
    return out


def fly(campaign: str, samples: list[int], plant: str, ndi_ku: list[float]) -> None:
    """Fly campaign samples; per controller: tracking cost, its split per signal, the gains' peaks; then
    NDI alone with each ku of ``ndi_ku`` (kq, ktheta as the scenario's)."""
    c = load_campaign(campaign)
    for k in samples:
        sc = c.scenario(k, plant)
        out = run_scenario(sc, plant)
        aircraft = load_aircraft(model_aircraft(sc, plant))
        segments = tracking_desired(aircraft, out.plant_trim, reference_schedule(sc, out.plant_trim),
                                    [cmd.time_s for cmd in sc.commands], sc.trim.altitude_ft)
        cmds = ", ".join(f"{cmd.channel} {cmd.size:+.1f}@{cmd.time_s:.1f}" for cmd in sc.commands)
        print(f"-- sample {k} ({plant}): {cmds}")
        for run in out.runs:
            split = tracking_split(run, segments)
            peaks = ""
            if "ku" in run.telemetry:
                tm = run.telemetry
                peaks = (f"; peaks ku {tm['ku'].max():.2f} kq {tm['kq'].max():.2f} ktheta {tm['ktheta'].max():.2f},"
                         f" time-mean {tm['ku'].mean():.2f}/{tm['kq'].mean():.2f}/{tm['ktheta'].mean():.2f}")
            print(f"   {run.controller:10s} tracking {run.info.get('jperf_tracking', math.nan):9.4g} = "
                  + " + ".join(f"{n} {v:.3g}" for n, v in zip(CHANNELS, split) if v > 0) + peaks)
        costs = []
        for ku in ndi_ku:
            one = sc.model_copy(update={"gains": sc.gains.model_copy(update={"ku": ku}), "controllers": ["ndi"]})
            costs.append(f"ku {ku:g}: {run_scenario(one, plant).runs[0].info['jperf_tracking']:.4g}")
        if costs:
            print("   ndi tracking cost by ku: " + ", ".join(costs))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--aircraft", nargs="+", default=["cessna182", "c172p"])
    p.add_argument("--dU", type=float, default=10.0, help="speed step, ft/s")
    p.add_argument("--dtheta", type=float, default=2.0, help="pitch step, deg")
    p.add_argument("--fly", type=int, nargs="*", help="also fly these samples of --campaign on --plant")
    p.add_argument("--campaign", default=str(ROOT / "campaigns" / "nominal_calm.yaml"))
    p.add_argument("--plant", default="jsbsim")
    p.add_argument("--ndi-ku", type=float, nargs="*", default=[], help="with --fly: NDI's cost at these ku too")
    args = p.parse_args()
    if args.fly:
        fly(args.campaign, args.fly, args.plant, args.ndi_ku)
        return
    for name in args.aircraft:
        ac = load_aircraft(name)
        cond = ac.design_condition
        model = controller_model(ac, cond.airspeed_fps, cond.altitude_ft)
        critic = cached_critic(ac)
        A, B = linearise(model)
        rc = np.array(critic.rc)
        K_snac = (B.T @ critic_gain(critic)) / rc[:, None]
        P = lqr_costate_matrix(A, B, critic.qc, critic.rc)
        K_lqr = (B.T @ P) / rc[:, None]
        n = model.norm
        print(f"== {name}: trim U {n.trim.state.U:.2f} ft/s, theta {math.degrees(n.trim.state.theta):.3f} deg, "
              f"elevator {math.degrees(n.trim.controls.elevator):.3f} deg, thrust {n.trim.controls.thrust:.1f} lbf")
        print(f"   B (normalised): u1 (elevator) col {np.round(B[:, 0], 4).tolist()}, u2 (thrust) col "
              f"{np.round(B[:, 1], 4).tolist()}")
        print(f"   open loop modes (1/s): {modes(A)}")
        print(f"   SNAC closed loop (critic at trim): {modes(A - B @ K_snac)}")
        print(f"   LQR closed loop:                   {modes(A - B @ K_lqr)}")
        print(f"   SNAC K (u1 row) {np.round(K_snac[0], 3).tolist()}  (u2 row) {np.round(K_snac[1], 3).tolist()}")
        ctrl = SNACNDIController(critic, Gains(0.2, 1.0, 2.0), inverse="exact", pitch_rate_feedback="eq34",
                                 r1=10.0, r2=1.0, max_gain_change=0.5, gain_change_rule="clip",
                                 min_gains=Gains(0.1, 0.5, 1.0))
        q_over_th = n.x_scale[2] / n.x_scale[3]
        for label, ref in ((f"U +{args.dU:g} ft/s", Reference(n.trim.state.U + args.dU, n.trim.state.theta)),
                           (f"theta +{args.dtheta:g} deg",
                            Reference(n.trim.state.U, n.trim.state.theta + math.radians(args.dtheta)))):
            ctrl.snac_model, ctrl._inv, ctrl.rejections = model, NDIInversion(model, "exact", "eq34"), 0
            ctrl.gains = ctrl.floor  # between commands the gains sit on their floors (docs/campaigns.md)
            ctrl._ref, ctrl._xm = None, None
            x0 = ctrl.commanded_equilibrium(ref)
            xs, ds = reference_trajectory(ctrl, x0, 10.0)
            # what the gains chase: ku* = -y1'/y1; (kq*, kth*) least squares of y2'' = -kq x3 - kth y2
            y1, y1d = xs[:, 0], ds[:, 0]
            big = np.abs(y1) > 0.05 * np.abs(y1).max()
            ku_star = np.median(-y1d[big] / y1[big])
            M = np.column_stack([-xs[:, 2], -xs[:, 3]])
            (kq_star, kth_star), *_ = np.linalg.lstsq(M, ds[:, 2] * q_over_th, rcond=None)
            g = gain_history(ctrl, model, ref, 10.0)
            print(f"   {label}: X0 {np.round(x0, 3).tolist()}; reference model max |x| "
                  f"{np.round(np.abs(xs).max(0), 2).tolist()}")
            print(f"      gains max ku {g[:, 0].max():.3f} kq {g[:, 1].max():.3f} ktheta {g[:, 2].max():.3f}; "
                  f"at 2 s {np.round(g[200], 3).tolist()}; chased ku* {ku_star:.3f}, kq* {kq_star:.3f}, "
                  f"ktheta* {kth_star:.3f}")


if __name__ == "__main__":
    main()
