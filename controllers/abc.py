"""Adaptive bias corrector (ABC), Eqs. (38)-(39): one bias neuron per loop.

.. math::

    \\dot W_{NN} = -\\sigma W_{NN} + \\eta E_{model}, \\qquad \\upsilon_{ADD} = W_{NN},
    \\qquad E_{model} = \\dot X^{des} - \\dot X^{act}

The velocity loop uses :math:`\\dot U^{des} - \\dot U^{act}` (ft/s^2), the pitch loop
:math:`\\dot Q^{des} - \\dot Q^{act}` (deg/s^2, the units of Eq. 34 with theta_max in
degrees). The desired accelerations are the controller's pseudo-controls before
correction; the bias is added to them (Eq. 37), so a persistent shortfall of the
achieved acceleration is learned and cancelled; sigma-modification keeps it bounded.

The neuron is updated once per control step, W <- W + (-sigma W + eta E): the
paper's eta and sigma are per sample, as in the discrete-time WSU bias corrector it
cites. Read as rates per second, eta = 0.13 would need about 8 s to learn a
failure; per sample (dt 0.01 s) it reproduces the paper's elevator-failure cost to
1% (docs/interpretation.md). A different control step therefore changes the
adaptation speed.
"""
from __future__ import annotations

import math

from aircraft_models.states import Observation


class BiasCorrector:
    telemetry_names = ("abc_w_velocity", "abc_w_pitch")

    def __init__(self, learning_rate_velocity: float, learning_rate_pitch: float, sigma: float = 1e-4) -> None:
        self.eta_u, self.eta_q, self.sigma = learning_rate_velocity, learning_rate_pitch, sigma
        self.reset()

    def reset(self) -> None:
        self.w_u = self.w_q = 0.0  # ft/s^2, deg/s^2
        self._last: tuple[float, float] | None = None  # desired accelerations of the previous step

    def correct(self, obs: Observation, nu1: float, nu3: float, inv, dt: float) -> tuple[float, float]:
        """Update the weights from the acceleration the previous command achieved, and return the
        corrected normalised pseudo-controls (x1', x3')."""
        xs = inv.xs
        Udot_des, Qdot_des = nu1 * xs[0], math.degrees(nu3 * xs[2])
        if self._last is not None and math.isfinite(obs.Udot):
            e_u = self._last[0] - obs.Udot
            e_q = self._last[1] - math.degrees(obs.Qdot)
            self.w_u += -self.sigma * self.w_u + self.eta_u * e_u
            self.w_q += -self.sigma * self.w_q + self.eta_q * e_q
        self._last = (Udot_des, Qdot_des)
        return (Udot_des + self.w_u) / xs[0], math.radians(Qdot_des + self.w_q) / xs[2]

    def telemetry(self) -> tuple[float, float]:
        return self.w_u, self.w_q
