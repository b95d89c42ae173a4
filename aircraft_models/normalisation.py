"""Normalised deviation variables about a trim, Eqs. 3-5, with the scales of Table 2.

.. math::

    x_1 = (U - U_{trim})/U_{max},\\; x_2 = (W - W_{trim})/W_{max},\\;
    x_3 = (Q - Q_{trim})/Q_{max},\\; x_4 = (\\theta - \\theta_{trim})/\\theta_{max}

    u_1 = (\\delta_e - \\delta_{e,trim})/\\delta_{e,max},\\; u_2 = (T - T_{trim})/T_{max}

Q, theta and elevator are in radians here; Table 2 gives their scales in degrees.
This is a change of variables, not a linearisation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .aircraft import NormalisationData
from .jit import kernel
from .states import Controls, LongitudinalState
from .trim import TrimPoint

__all__ = ["Normalisation", "normalised_state_kernel"]


@kernel
def normalised_state_kernel(trim, xs, U, W, Q, theta):
    """Eq. 5: X about the trim ``trim`` (U, W, Q, theta) with the scales ``xs``."""
    return (U - trim[0]) / xs[0], (W - trim[1]) / xs[1], (Q - trim[2]) / xs[2], (theta - trim[3]) / xs[3]


@dataclass(frozen=True)
class Normalisation:
    """The normalised deviations of Eqs. 3-5 about a trim: states over ``x_scale``, controls over ``u_scale``."""

    trim: TrimPoint
    x_scale: tuple[float, float, float, float]  # U_max ft/s, W_max ft/s, Q_max rad/s, theta_max rad
    u_scale: tuple[float, float]  # elevator_max rad, thrust_max lbf

    @classmethod
    def from_data(cls, trim: TrimPoint, data: NormalisationData) -> "Normalisation":
        """The normalisation about ``trim`` with an aircraft's Table 2 scales (deg converted to rad)."""
        return cls(trim,
                   (data.U_max_fps, data.W_max_fps, math.radians(data.Q_max_dps), math.radians(data.theta_max_deg)),
                   (math.radians(data.elevator_max_deg), data.thrust_max_lbf))

    # scalar forms, for the controllers' per-step work (each controller normalises here, once)
    def normalised_state(self, s: LongitudinalState) -> tuple[float, float, float, float]:
        """Eq. 5: X about the trim (:func:`normalised_state_kernel`)."""
        t = self.trim.state
        return normalised_state_kernel((t.U, t.W, t.Q, t.theta), tuple(map(float, self.x_scale)),
                                       s.U, s.W, s.Q, s.theta)

    def normalised_controls(self, c: Controls) -> tuple[float, float]:
        """Eq. 5: U about the trim."""
        t, us = self.trim.controls, self.u_scale
        return (c.elevator - t.elevator) / us[0], (c.thrust - t.thrust) / us[1]

    def physical_controls(self, u1: float, u2: float) -> Controls:
        """Eq. 5 inverted: elevator (rad) and thrust (lbf) from normalised u1, u2."""
        t, us = self.trim.controls, self.u_scale
        return Controls(t.elevator + u1 * us[0], t.thrust + u2 * us[1])

    def cost_scale(self) -> np.ndarray:
        """Eq. 5's scales in the cost's units (harness/judge/cost.py): U, W ft/s, Q deg/s, theta deg, elevator
        deg, thrust lbf; a deviation in those units divided by them is normalised."""
        xs, us = self.x_scale, self.u_scale
        return np.array([xs[0], xs[1], math.degrees(xs[2]), math.degrees(xs[3]), math.degrees(us[0]), us[1]])

    def cost_deviations_to_normalised(self, dev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 5 for deviations in the cost's units, (n, 6): U, W ft/s, Q deg/s, theta deg, elevator deg,
        thrust lbf (harness/judge/cost.py) -> normalised X (n, 4) and U (n, 2)."""
        scale = self.cost_scale()
        return dev[:, :4] / scale[:4], dev[:, 4:] / scale[4:]

    def state_to_normalised(self, s: LongitudinalState) -> np.ndarray:
        """X = (state - trim state) / x_scale (Eq. 3)."""
        return (np.asarray(s, dtype=float) - np.asarray(self.trim.state)) / np.asarray(self.x_scale)

    def state_to_physical(self, x: np.ndarray) -> LongitudinalState:
        """The state of normalised deviation ``x``: trim state + x * x_scale."""
        return LongitudinalState(*(np.asarray(self.trim.state) + np.asarray(x) * np.asarray(self.x_scale)).tolist())

    def controls_to_normalised(self, c: Controls) -> np.ndarray:
        """U = (controls - trim controls) / u_scale (Eq. 4)."""
        return (np.asarray(c, dtype=float) - np.asarray(self.trim.controls)) / np.asarray(self.u_scale)

    def controls_to_physical(self, u: np.ndarray) -> Controls:
        """The controls of normalised deviation ``u``: trim controls + u * u_scale."""
        return Controls(*(np.asarray(self.trim.controls) + np.asarray(u) * np.asarray(self.u_scale)).tolist())
