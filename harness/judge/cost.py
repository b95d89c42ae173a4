"""The performance cost of Eq. 42, in physical units.

.. math::

    J_{perf} = \\frac12 \\int_0^{t_f} (E_X^T Q_c E_X + E_U^T R_c E_U)\\, dt

with :math:`E_X = (U - U^{des}, W - W^{des}, Q - Q^{des}, \\theta - \\theta^{des})` in
ft/s, ft/s, deg/s, deg and :math:`E_U = (\\delta_e - \\delta_e^{des}, T - T^{des})` in
deg and lbf; Qc = diag(2.5, 0, 0, 2.5), Rc = diag(2.5, 2.5) (Sec. V). The desired
values are the steady state at the commanded outputs (the trim for a regulator).
"""
from __future__ import annotations

import math

import numpy as np

from aircraft_models.jit import kernel
from aircraft_models.trim import TrimPoint
from controllers.base import QC_PAPER, RC_PAPER  # declared once, for Eqs. 13, 42

__all__ = ["cost_integrals_kernel", "desired_vector", "jperf", "jperf_kernel", "normalised_cost", "weights"]


def desired_vector(desired: TrimPoint) -> np.ndarray:
    """(U, W, Q, theta, elevator, thrust) in the cost's units: ft/s, ft/s, deg/s, deg, deg, lbf."""
    s, c = desired.state, desired.controls  # math.degrees: numpy's product to the bit, without a ufunc a number
    return np.array([s.U, s.W, math.degrees(s.Q), math.degrees(s.theta), math.degrees(c.elevator), c.thrust])


def weights(qc: tuple[float, ...] = QC_PAPER, rc: tuple[float, ...] = RC_PAPER) -> np.ndarray:
    """Eq. 42's weights on (U, W, Q, theta, elevator, thrust): diag(Qc), then diag(Rc)."""
    return np.array([*qc, *rc], dtype=float)


def jperf(t: np.ndarray, signals: np.ndarray, desired: TrimPoint,
          qc: tuple[float, ...] = QC_PAPER, rc: tuple[float, ...] = RC_PAPER) -> float:
    """Eq. 42 by the trapezoidal rule over the logged samples.

    ``signals`` is (n, 6): U, W, Q, theta, elevator, thrust in the cost's units.
    """
    return float(jperf_kernel(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(signals, dtype=float),
                              desired_vector(desired), weights(qc, rc)))


@kernel
def cost_integrals_kernel(t, signals, bounds, desired, inv_scale, w):
    """Eq. 42 (Eq. 13 with ``inv_scale`` the reciprocals of the normalisation's scales), several integrals of one
    run's signals: integral ``i`` is the trapezoidal integral of (1/2) sum_j w_j ((signal_j - desired_ij)
    inv_scale_ij)^2 over the samples bounds_i0 .. bounds_i1 - 1.

    ``signals`` is (channels, samples): a channel a row, as a compiled loop logs them. The integrand is summed a
    channel at a time over all the samples (independent sums, which the compiler vectorises), in the order of a
    sample-by-sample loop: unscaled (``inv_scale`` 1) the integral is that loop's to the last bit, scaled within
    a rounding of each term of a division by the scale. Returns the integrals."""
    m, n_ch = bounds.shape[0], signals.shape[0]
    total = np.zeros(m)
    work = np.empty(t.shape[0])
    for i in range(m):
        i0, i1 = bounds[i, 0], bounds[i, 1]
        f, ti = work[i0:i1], t[i0:i1]  # views from 0: the loops below then vectorise (3-4x)
        f[:] = 0.0
        for j in range(n_ch):
            d, s, wj, row = desired[i, j], inv_scale[i, j], w[j], signals[j, i0:i1]
            for k in range(i1 - i0):
                e = (row[k] - d) * s
                f[k] += e * e * wj
        acc = 0.0
        for k in range(1, i1 - i0):
            acc += 0.5 * (ti[k] - ti[k - 1]) * (0.5 * f[k] + 0.5 * f[k - 1])
        total[i] = acc
    return total


@kernel
def jperf_kernel(t, signals, desired, w):
    """Eq. 42 over every sample of ``signals`` (samples, channels) (:func:`cost_integrals_kernel`)."""
    bounds = np.zeros((1, 2), np.int64)
    bounds[0, 1] = t.shape[0]
    return cost_integrals_kernel(t, signals.T, bounds, desired.reshape((1, desired.shape[0])),
                                 np.ones((1, signals.shape[1])), w)[0]


def normalised_cost(t: np.ndarray, X: np.ndarray, U: np.ndarray,
                    qc: tuple[float, ...] = QC_PAPER, rc: tuple[float, ...] = RC_PAPER) -> float:
    """The cost SNAC minimises, Eq. 13: (1/2) int X^T Qc X + U^T Rc U dt, normalised variables, by the
    trapezoidal rule (the integral of :func:`jperf_kernel` with zero desired values)."""
    S = np.ascontiguousarray(np.hstack([X, U]), dtype=float)
    return float(jperf_kernel(np.ascontiguousarray(t, dtype=float), S, np.zeros(S.shape[1]), weights(qc, rc)))
