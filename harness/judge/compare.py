"""Trace comparison: where two time series of the same channels differ beyond a tolerance.

Used by the golden-trace tests (tests/test_golden.py: every analytic scenario against
tests/golden/*.csv.gz, within :data:`REGRESSION_TOLERANCE`). The report names, per
channel over tolerance, the time of the worst error, the difference, the reference
value and the value found (after JSBSim's ``FindDifferences``). :func:`worst_difference` is the one
channel comparison: the golden tests (through :func:`compare_traces`) and ``harness regress``
(harness/studies/regress.py, with its per-channel {abs, rel} tolerances) both take it. ``harness
fidelity`` asks another question (how far two plants' runs differ over the samples where both are
finite, as an RMS and a largest difference) and keeps its own measure in
harness/studies/fidelity.py ``channel_diffs``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["Difference", "REGRESSION_TOLERANCE", "compare_traces", "worst_difference"]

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


def worst_difference(reference: np.ndarray, value: np.ndarray) -> tuple[int, float]:
    """The sample where ``value`` is furthest from ``reference``, and that distance.

    NaN on both sides is agreement (a run that ended on both); NaN on one side only is an infinite
    difference, so a channel that stops or goes non-finite on one side is never within tolerance.

    Parameters
    ----------
    reference, value : the two series, of one length

    Returns
    -------
    (index, absolute difference) of the worst sample
    """
    err = np.abs(value - reference)
    err = np.where(np.isnan(reference) & np.isnan(value), 0.0, np.where(np.isnan(err), np.inf, err))
    i = int(np.argmax(err))
    return i, float(err[i])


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
            i, err = worst_difference(a, b)
            if err > tol:
                out.append(Difference(ctrl, ch, float(t[i]), float(b[i] - a[i]), float(a[i]), float(b[i])))
    return out
