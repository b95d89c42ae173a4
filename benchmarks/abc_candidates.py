"""Issue 23, item 1: the bias-corrector candidates on the offset case, measured (docs/interpretation.md, 11).

Flies ``tests/data/elevator_offset_steps.yaml`` (elevator offset -1.5 deg from 2 s, +2 deg pitch step at
4 s, -8 ft/s speed step at 14 s, 40 s), as shipped and with the plant's Cm_alpha at 0.4 of its value
(a c.g.-like aft shift, from 0 s), with NDI and SNAC-NDI and each corrector:

- ``+abc``: the shipped default, the modelling error for the *commands* passed through the actuators
  the controllers' model knows (:class:`controllers.bias_corrector.CommandedControlsCorrector`);
- ``+abc_hedged``: pseudo-control hedging of Eq. 39 (defined here only, Python loop): the desired minus
  the measured acceleration, less the hedge model(X, u_cmd) - model(X, u_model), u_model the same
  actuator model's output;
- ``+abc_achieved``: the modelling error for the achieved elevator (the earlier default);
- ``+abc_desired``: Eq. 39 as the paper writes it.

Prints, per case and controller: status, verdict, Jperf (Eq. 42), the final U and theta errors.

    python benchmarks/abc_candidates.py [--plant jsbsim]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from aircraft_models.affine import fg_kernel  # noqa: E402  (after the sys.path entry above)
from controllers import registry  # noqa: E402
from controllers.bias_corrector import CommandedControlsCorrector, apply_bias_kernel  # noqa: E402
from harness.api import scenario_with  # noqa: E402
from harness.run import run_scenario  # noqa: E402
from harness.scenario import load_scenario  # noqa: E402

CASE = ROOT / "tests" / "data" / "elevator_offset_steps.yaml"
SUFFIXES = ("+abc", "+abc_hedged", "+abc_achieved", "+abc_desired")


class HedgedDesiredCorrector(CommandedControlsCorrector):
    """Pseudo-control hedging of Eq. 39: E = desired - measured - (model(X, u_cmd) - model(X, u_model))."""

    def reset(self) -> None:
        super().reset()
        self._last: tuple[float, float] | None = None  # the previous step's desired accelerations

    def correct(self, obs, nu1, nu3, inv, dt, last_command=None):
        xs = inv.xs
        thrust = self._expected_thrust(obs, last_command, dt)
        elevator = self._expected_elevator(obs, last_command, dt)
        if self._last is not None and math.isfinite(obs.Udot) and last_command is not None:
            x = inv.normalised_state(obs)
            tc = inv.trim_controls
            F, G = fg_kernel(inv.model.c, *x)

            def acc(de, T):
                u1, u2 = (de - tc.elevator) / inv.us[0], (T - tc.thrust) / inv.us[1]
                return ((F[0] + G[0][0] * u1 + G[0][1] * u2) * xs[0],
                        math.degrees((F[2] + G[2][0] * u1 + G[2][1] * u2) * xs[2]))

            cu, cq = acc(last_command.elevator, self.act.clip_thrust(last_command.thrust))
            mu, mq = acc(elevator, thrust)
            self.e_u = self._last[0] - obs.Udot - (cu - mu)
            self.e_q = self._last[1] - math.degrees(obs.Qdot) - (cq - mq)
            wu, wq = self.w_max
            self.w_u = min(max(self.w_u - self.sigma * self.w_u + self.eta_u * self.e_u, -wu), wu)
            self.w_q = min(max(self.w_q - self.sigma * self.w_q + self.eta_q * self.e_q, -wq), wq)
        self._last = (nu1 * xs[0], math.degrees(nu3 * xs[2]))
        return apply_bias_kernel(nu1, nu3, xs[0], xs[2], self.w_u, self.w_q)


def _register_hedged() -> None:
    """``+abc_hedged`` in this process only."""
    registry.CORRECTORS["+abc_hedged"] = "hedged_desired"
    shipped = registry.bias_corrector

    def bias_corrector(settings, entry):
        if registry.corrector_kind(entry) != "hedged_desired":
            return shipped(settings, entry)
        from aircraft_models.actuators import Actuators

        return HedgedDesiredCorrector(Actuators(settings.aircraft.actuators), settings.learning_rate_velocity,
                                      settings.learning_rate_pitch, sigma=settings.sigma,
                                      max_weight_velocity=settings.max_weight_velocity,
                                      max_weight_pitch=settings.max_weight_pitch)

    registry.bias_corrector = bias_corrector


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", choices=("analytic", "jsbsim"), default="analytic")
    args = ap.parse_args()
    _register_hedged()
    base = load_scenario(CASE)
    ctrls = [c + s for c in ("ndi", "snac_ndi") for s in SUFFIXES]
    print(f"| case ({args.plant}) | controller | status | verdict | Jperf | final U err ft/s | final theta err deg |")
    print("|---|---|---|---|---|---|---|")
    for label, extra in (("offset", []), ("offset + Cm_alpha true x0.4", [{"kind": "cm_alpha_true", "factor": 0.4}])):
        sc = scenario_with(base, controllers=ctrls,
                           failures=[f.model_dump() for f in base.failures] + extra)
        for r in run_scenario(sc, plant_kind=args.plant).runs:
            i = r.info
            print(f"| {label} | {r.controller} | {r.status} | {r.verdict} | {i.get('jperf', math.nan):.4g} | "
                  f"{i.get('final_U_error_fps', math.nan):.3g} | {i.get('final_theta_error_deg', math.nan):.3g} |",
                  flush=True)


if __name__ == "__main__":
    main()
