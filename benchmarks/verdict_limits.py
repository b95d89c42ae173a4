"""The measurements behind the turbulence criteria of harness/judge/verdicts.py (docs/verdicts.md).

Every shipped controller and the aircraft with its controls held at trim ("fixed_controls", the gust
response of the trimmed aircraft) hold trim for 40 s in light, moderate and severe Dryden turbulence
(MIL-F-8785C at 1000 ft), five seeds each, on the analytic plant. Printed per intensity and
controller, worst over the seeds: the final window's gust ratios (RMS pitch error over sigma_w / V,
RMS airspeed error over sigma_u), tracking offsets beyond three standard errors, and the elevator
chatter time, which turbulence drives and which is therefore judged in calm air only.

    PYTHONPATH=$PWD python benchmarks/verdict_limits.py [--seeds 5] [--plant analytic]
"""
from __future__ import annotations

import argparse
import itertools

import pandas as pd

from aircraft_models.states import Controls
from controllers import registry
from harness.run import run_scenario
from harness.scenario import Scenario

METRICS = ("gust_rms_theta_ratio_nd", "gust_rms_U_ratio_nd", "tracking_offset_theta_deg", "tracking_offset_U_fps",
           "elevator_chatter_s")
CONTROLLERS = ("ndi", "ndi+abc", "snac_ndi", "snac_ndi+abc", "snac_ndi_sensed+abc", "fixed_controls")


class FixedControls:
    """The trimmed aircraft left alone: the model's trim elevator and thrust, whatever is sensed."""

    name, telemetry_names = "fixed_controls", ()

    def reset(self, model, observation) -> None:
        self.controls = Controls(model.det, model.Tt)

    def update(self, t, obs, ref, dt) -> Controls:
        return self.controls

    def set_model(self, model) -> None:
        pass

    def telemetry(self) -> tuple[float, ...]:
        return ()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--plant", default="analytic")
    args = ap.parse_args()
    registry.CONTROLLERS["fixed_controls"] = registry.ControllerEntry(
        lambda settings, corrector, entry: FixedControls(), adaptive=False)
    registry._table.cache_clear()
    rows = []
    for intensity, seed in itertools.product(("light", "moderate", "severe"), range(args.seeds)):
        sc = Scenario.model_validate(dict(
            name="turbulence_hold", aircraft="cessna182", plant=args.plant, duration_s=40, dt_s=0.01, seed=seed,
            trim=dict(airspeed_fps=168.9, altitude_ft=1000), controllers=list(CONTROLLERS),
            gains=dict(ku=0.2, kq=1.0, ktheta=2.0), atmosphere=dict(turbulence=dict(intensity=intensity))))
        for r in run_scenario(sc).runs:
            rows.append({"intensity": intensity, "controller": r.controller, "seed": seed, "verdict": r.verdict,
                         **{m: r.metrics.get(m) for m in METRICS}})
    df = pd.DataFrame(rows)
    worst = df.groupby(["intensity", "controller"], sort=False)[list(METRICS)].max()
    pd.set_option("display.width", 200)
    print(f"worst of {args.seeds} seeds, final window 30-40 s, {args.plant} plant")
    print(worst.round(3).to_string())
    print("\nverdicts:", df.groupby("controller")["verdict"].value_counts().unstack(fill_value=0).to_string())


if __name__ == "__main__":
    main()
