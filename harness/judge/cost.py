"""The performance cost of Eq. 42, in physical units.

.. math::

    J_{perf} = \\frac12 \\int_0^{t_f} (E_X^T Q_c E_X + E_U^T R_c E_U)\\, dt

with :math:`E_X = (U - U^{des}, W - W^{des}, Q - Q^{des}, \\theta - \\theta^{des})` in
ft/s, ft/s, deg/s, deg and :math:`E_U = (\\delta_e - \\delta_e^{des}, T - T^{des})` in
deg and lbf; Qc = diag(2.5, 0, 0, 2.5), Rc = diag(2.5, 2.5) (Sec. V). The desired
values are the steady state at the commanded outputs (the trim for a regulator).
"""
from __future__ import annotations

import numpy as np

from aircraft_models.jit import kernel
from aircraft_models.trim import TrimPoint
from controllers.base import QC_PAPER, RC_PAPER  # declared once, for Eqs. 13, 42

__all__ = ["desired_vector", "jperf", "jperf_kernel", "normalised_cost"]


def desired_vector(desired: TrimPoint) -> np.ndarray:
    """(U, W, Q, theta, elevator, thrust) in the cost's units: ft/s, ft/s, deg/s, deg, deg, lbf."""
    s, c = desired.state, desired.controls
    return np.array([s.U, s.W, np.degrees(s.Q), np.degrees(s.theta), np.degrees(c.elevator), c.thrust])


def jperf(t: np.ndarray, signals: np.ndarray, desired: TrimPoint,
          qc: tuple[float, ...] = QC_PAPER, rc: tuple[float, ...] = RC_PAPER) -> float:
    """Eq. 42 by the trapezoidal rule over the logged samples.

    ``signals`` is (n, 6): U, W, Q, theta, elevator, thrust in the cost's units.
    """
    return float(jperf_kernel(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(signals, dtype=float),
                              desired_vector(desired), np.array([*qc, *rc], dtype=float)))


@kernel
def jperf_kernel(t, signals, desired, w):
    """Eq. 42: trapezoidal integral of (1/2) sum_j w_j (signal_j - desired_j)^2 over the samples."""
    total = 0.0
    prev = 0.0
    for k in range(t.shape[0]):
        f = 0.0
        for j in range(signals.shape[1]):
            e = signals[k, j] - desired[j]
            f += e * e * w[j]
        f *= 0.5
        if k > 0:
            total += 0.5 * (t[k] - t[k - 1]) * (f + prev)
        prev = f
    return total


def normalised_cost(t: np.ndarray, X: np.ndarray, U: np.ndarray,
                    qc: tuple[float, ...] = QC_PAPER, rc: tuple[float, ...] = RC_PAPER) -> float:
    """The cost SNAC minimises, Eq. 13: (1/2) int X^T Qc X + U^T Rc U dt, normalised variables, by the
    trapezoidal rule (the integral of :func:`jperf_kernel` with zero desired values)."""
    S = np.ascontiguousarray(np.hstack([X, U]), dtype=float)
    return float(jperf_kernel(np.ascontiguousarray(t, dtype=float), S, np.zeros(S.shape[1]),
                              np.array([*qc, *rc], dtype=float)))
