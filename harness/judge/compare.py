"""Trace comparison: where two time series of the same channels differ beyond a tolerance.

Used by the golden-trace tests (tests/test_golden.py: every analytic scenario against
tests/golden/*.csv.gz, within :data:`REGRESSION_TOLERANCE`). The report names, per
channel over tolerance, the time of the worst error, the difference, the reference
value and the value found (after JSBSim's ``FindDifferences``). ``harness regress``
(harness/studies/regress.py) compares its decimated traces with its own per-channel {abs, rel}
tolerances, and ``harness fidelity`` compares metrics; neither uses this module.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["Difference", "REGRESSION_TOLERANCE", "compare_traces"]

#: absolute tolerances per channel for a rerun of the same physics (units of the channel)
REGRESSION_TOLERANCE = {
    "U_fps": 1e-3, "W_fps": 1e-3, "Q_dps": 1e-3, "theta_deg": 1e-4, "elevator_deg": 1e-3, "thrust_lbf": 1e-2,
}


@dataclass(frozen=True)
class Difference:
    """The worst difference on one channel of one controller's trace: when, by how much, and both values."""

    controller: str
    channel: str
    t_s: float
    delta: float
    reference: float
    value: float

    def __str__(self) -> str:
        return (f"{self.controller}/{self.channel}: worst at t = {self.t_s:.2f} s, delta {self.delta:+.6g} "
                f"(reference {self.reference:.6g}, value {self.value:.6g})")


def compare_traces(reference: pd.DataFrame, candidate: pd.DataFrame,
                   tolerance: dict[str, float] = REGRESSION_TOLERANCE) -> list[Difference]:
    """Differences beyond ``tolerance`` between two long-format traces (columns controller, t_s, channels).

    A controller or time grid present in one and not the other is itself a difference.
    """
    out: list[Difference] = []
    for ctrl in sorted(set(reference.controller) | set(candidate.controller)):
        ref, cand = reference[reference.controller == ctrl], candidate[candidate.controller == ctrl]
        if ref.empty or cand.empty or len(ref) != len(cand) or not np.allclose(ref.t_s.to_numpy(), cand.t_s.to_numpy()):
            out.append(Difference(ctrl, "t_s", float("nan"), float(len(cand) - len(ref)), len(ref), len(cand)))
            continue
        t = ref.t_s.to_numpy()
        for ch, tol in tolerance.items():
            a, b = ref[ch].to_numpy(), cand[ch].to_numpy()
            err = np.abs(b - a)
            err = np.where(np.isnan(a) & np.isnan(b), 0.0, np.where(np.isnan(err), np.inf, err))
            i = int(np.argmax(err))
            if err[i] > tol:
                out.append(Difference(ctrl, ch, float(t[i]), float(b[i] - a[i]), float(a[i]), float(b[i])))
    return out
