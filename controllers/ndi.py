"""Nonlinear dynamic inversion, Eqs. 20-25, and the approximate inverse, Eqs. 33-34.

Outputs y1 = x1 (forward velocity, relative degree 1) and y2 = x4 (pitch angle,
relative degree 2), in the normalised variables of Eq. 5. The desired
dynamics (pseudo-controls) are

.. math::

    \\dot y_1 = \\dot y_1^{des} - k_u (y_1 - y_1^{des})                       \\quad (20)

    \\ddot y_2 = \\ddot y_2^{des} - k_q(\\dot y_2 - \\dot y_2^{des}) - k_\\theta (y_2 - y_2^{des})  \\quad (23)

and the inversions of Eqs. 22, 25 solve the rows of Eq. 6 for thrust and
elevator, each with the other control held at its last command, as the paper does.

The paper states the pitch-rate feedback two ways: Eq. 23 multiplies ``kq`` by
the output rate dy2/dt = Q/theta_max, Eq. 34 by the normalised pitch rate
x3 = Q/Q_max, a factor theta_max/Q_max (about 9.7) apart. ``pitch_rate_feedback``
selects one; see docs/interpretation.md for which reproduces the paper.
"""
from __future__ import annotations

import math
from typing import Literal

from aircraft_models.affine import AffineModel, fg_kernel, pitch_beyond_kernel
from aircraft_models.atmosphere import isa_density
from aircraft_models.jit import kernel
from aircraft_models.normalisation import normalised_state_kernel
from aircraft_models.states import Controls, Observation

from .base import ControllerSettings, Gains, Reference

__all__ = ["Inverse", "NDIController", "NDIInversion", "PitchRateFeedback", "from_settings",
           "invert_approximate_kernel", "invert_exact_kernel", "pseudo_controls_kernel"]

Inverse = Literal["exact", "approximate"]
PitchRateFeedback = Literal["eq23", "eq34"]


@kernel
def pseudo_controls_kernel(ku, kq, ktheta, x3, e1, e2, y2dot_trim, q_over_th, eq23):
    """Eq. 20 and Eq. 23 (``eq23``: kq on dy2/dt = y2dot_trim + x3 Q_max/theta_max) or Eq. 34
    (kq on x3): the desired x1', x3', normalised; step commands, so zero reference derivatives."""
    nu1 = -ku * e1
    if eq23:
        nu3 = (-kq * (y2dot_trim + x3 * q_over_th) - ktheta * e2) / q_over_th
    else:
        nu3 = (-kq * x3 - ktheta * e2) / q_over_th
    return nu1, nu3


@kernel
def invert_exact_kernel(c, x1, x2, x3, x4, nu1, nu3, u1_prev, wash, cm_alpha2, thrust):
    """Eqs. 22, 25: thrust from the x1' row with the elevator at its last command, then the
    elevator from the x3' row with that thrust (F, G of Eq. 6 from the model constants ``c``).

    ``wash``, ``cm_alpha2`` (0 in the paper's model, :attr:`AffineModel.wash`): an identified aircraft's
    pitch beyond Eq. 6 (:func:`~aircraft_models.affine.pitch_beyond_kernel`), the prop wash at the
    propeller's present ``thrust`` (lbf, the achieved one: the engine lags its command, the surface sees
    what it gives now); Eq. 25 solves with it."""
    F, G = fg_kernel(c, x1, x2, x3, x4)
    u2 = (nu1 - F[0] - G[0][0] * u1_prev) / G[0][1]  # Eq. 22
    f, k = pitch_beyond_kernel(c, x1, x2, wash, cm_alpha2, thrust)  # x3' gains f + k (de_t + de_s u1)
    u1 = (nu3 - F[2] - f - G[2][1] * u2 - k * c[4]) / (G[2][0] + k * c[10])  # Eq. 25
    return u1, u2


@kernel
def invert_approximate_kernel(k, U, W, Q, th, Udot_des, Qdot_des):
    """Eqs. 33-34, with C_D(delta_e) ~ 0 and W' ~ 0 (so alpha' ~ -W U'/V^2); ``k`` the constants
    of :meth:`NDIInversion.set_model`. Returns normalised (u1, u2)."""
    (rho, S, c, m, g, iyy, dT, phiT, U1, CD0, CDK, CL0, CLa, Cm0, Cma, Cmq, Cmad, Cmde,
     de_t, T_t, de_s, T_s) = k
    V2 = U * U + W * W
    V = math.sqrt(V2)
    alpha = math.atan2(W, U)
    qS = 0.5 * rho * V2 * S
    CD = CD0 + CDK * (CL0 + CLa * alpha) ** 2
    T = (m * Udot_des + m * g * math.sin(th - alpha) + qS * CD) / math.cos(alpha + phiT)
    alphadot = -W * Udot_des / V2
    Cm_de0 = Cm0 + Cma * alpha + Cmq * Q * c / (2 * V) + Cmad * alphadot * c / (2 * U1)
    qSc_Cmde = qS * c * Cmde
    de = iyy * Qdot_des / qSc_Cmde + T * dT / qSc_Cmde - Cm_de0 / Cmde
    return (de - de_t) / de_s, (T - T_t) / T_s


class NDIInversion:
    """Pseudo-controls and their inversion for one model; shared by NDI and SNAC-NDI."""

    def __init__(self, model: AffineModel, inverse: Inverse, pitch_rate_feedback: PitchRateFeedback) -> None:
        self.inverse = inverse
        self.pitch_rate_feedback = pitch_rate_feedback
        self.set_model(model)

    def set_model(self, model: AffineModel) -> None:
        """Invert ``model`` (its normalisation and trim) from now on."""
        self.model = model
        self.norm = n = model.norm
        self.trim_state, self.trim_controls = n.trim.state, n.trim.controls
        self.xs, self.us = tuple(map(float, n.x_scale)), tuple(map(float, n.u_scale))
        self.q_over_th = self.xs[2] / self.xs[3]  # Q_max / theta_max
        ac = model.aircraft
        self._m, self._g, self._iyy = ac.mass.mass_slug, ac.mass.g_fps2, ac.mass.iyy_slugft2
        self._S, self._c, self._dT = ac.geometry.wing_area_ft2, ac.geometry.chord_ft, ac.geometry.thrust_offset_ft
        self._phiT = math.radians(ac.geometry.thrust_angle_deg)
        self._rho = isa_density(n.trim.altitude_ft)
        a = ac.aero
        self.trim4 = tuple(float(v) for v in self.trim_state)
        self.y2dot_trim = self.trim_state.Q / self.xs[3]
        self.approx = tuple(float(v) for v in (
            self._rho, self._S, self._c, self._m, self._g, self._iyy, self._dT, self._phiT, self.trim_state.U,
            a.CD0, a.CDK, a.CL0, a.CL_alpha, a.Cm0, a.Cm_alpha, a.Cm_q, a.Cm_alphadot, a.Cm_de,
            self.trim_controls.elevator, self.trim_controls.thrust, self.us[0], self.us[1]))

    def normalised_state(self, obs: Observation) -> tuple[float, float, float, float]:
        """Eq. 5: X about the model's trim."""
        s = obs.state
        return normalised_state_kernel(self.trim4, self.xs, s.U, s.W, s.Q, s.theta)

    def normalised_controls(self, c: Controls) -> tuple[float, float]:
        """Eq. 5: U about the model's trim."""
        return self.norm.normalised_controls(c)

    def normalise(self, obs: Observation, ref: Reference) -> tuple[tuple[float, ...], float, float]:
        """Normalised state X and the output errors e1 = y1 - y1des, e2 = y2 - y2des."""
        t, xs = self.trim_state, self.xs
        x = self.normalised_state(obs)
        return x, x[0] - (ref.U - t.U) / xs[0], x[3] - (ref.theta - t.theta) / xs[3]

    def pseudo_controls(self, x: tuple[float, ...], e1: float, e2: float, gains: Gains) -> tuple[float, float]:
        """Desired x1' (Eq. 20) and x3' (Eq. 23 or 34), normalised; commands are steps, so
        the reference derivatives are zero."""
        return pseudo_controls_kernel(gains.ku, gains.kq, gains.ktheta, x[2], e1, e2, self.y2dot_trim,
                                      self.q_over_th, self.pitch_rate_feedback == "eq23")

    def invert(self, obs: Observation, x: tuple[float, ...], nu1: float, nu3: float,
               u_prev: tuple[float, float]) -> tuple[float, float]:
        """Normalised controls (u1, u2) giving x1' = nu1 and x3' = nu3."""
        if self.inverse == "exact":
            return invert_exact_kernel(self.model.c, x[0], x[1], x[2], x[3], nu1, nu3, u_prev[0], self.model.wash,
                                       self.model.cm_alpha2, obs.controls.thrust)
        return self._approximate(obs, nu1 * self.xs[0], nu3 * self.xs[2])

    def _approximate(self, obs: Observation, Udot_des: float, Qdot_des: float) -> tuple[float, float]:
        """Eq. 33: :func:`invert_approximate_kernel`."""
        s = obs.state
        return invert_approximate_kernel(self.approx, s.U, s.W, s.Q, s.theta, Udot_des, Qdot_des)

    def to_physical(self, u1: float, u2: float) -> Controls:
        """Normalised controls (u1, u2) as physical ones (elevator rad, thrust lbf)."""
        return self.norm.physical_controls(u1, u2)


class NDIController:
    """NDI with constant gains (Eqs. 20-25, or 33-34 with ``inverse='approximate'``),
    optionally with an adaptive bias corrector adding to its pseudo-controls."""

    def __init__(self, gains: Gains, inverse: Inverse, pitch_rate_feedback: PitchRateFeedback,
                 adaptation=None, name: str = "ndi") -> None:
        self.name = name
        self.gains = gains
        self._inverse, self._prf = inverse, pitch_rate_feedback
        self.adaptation = adaptation
        self.telemetry_names = ("ku", "kq", "ktheta") + (adaptation.telemetry_names if adaptation else ())
        self._inv: NDIInversion | None = None
        self._u = (0.0, 0.0)
        self._cmd: Controls | None = None

    def reset(self, model: AffineModel, observation: Observation) -> None:
        """Start a run with ``model`` (:meth:`Controller.reset`). The bias corrector, if any, starts from zero."""
        self._inv = NDIInversion(model, self._inverse, self._prf)
        self._u = (0.0, 0.0)
        self._cmd = None
        if self.adaptation:
            self.adaptation.reset()

    def set_model(self, model: AffineModel) -> None:
        """Invert ``model`` from now on (a model-error failure)."""
        self._inv.set_model(model)

    @property
    def inversion(self) -> NDIInversion:
        """The pseudo-controls and inversion of the current model (after :meth:`reset`)."""
        if self._inv is None:
            raise RuntimeError(f"{self.name}: no inversion before reset()")
        return self._inv

    @property
    def held_controls(self) -> tuple[float, float]:
        """The normalised controls (u1, u2) of the last command: Eq. 22 solves for thrust with the elevator
        held at its last command, a one-sample memory (a linearisation closes it as u_prev = u,
        :mod:`harness.analysis.linear`)."""
        return self._u

    @held_controls.setter
    def held_controls(self, u: tuple[float, float]) -> None:
        """Hold ``u`` (normalised) as the last command (a linearisation about a time of a run)."""
        self._u = (float(u[0]), float(u[1]))

    def current_gains(self, t: float, x: tuple[float, ...], e1: float, e2: float, ref: Reference,
                      dt: float) -> Gains:
        """The gains of this step: constant for NDI; SNAC-NDI schedules them online."""
        return self.gains

    def update(self, t: float, obs: Observation, ref: Reference, dt: float) -> Controls:
        """Eqs. 20-25 (or 33-34): the command for this step, with the bias correction of Eqs. 38-39 when adaptive."""
        inv = self._inv
        x, e1, e2 = inv.normalise(obs, ref)
        nu1, nu3 = inv.pseudo_controls(x, e1, e2, self.current_gains(t, x, e1, e2, ref, dt))
        if self.adaptation:
            nu1, nu3 = self.adaptation.correct(obs, nu1, nu3, inv, dt, self._cmd)
        self._u = inv.invert(obs, x, nu1, nu3, self._u)
        self._cmd = inv.to_physical(*self._u)
        return self._cmd

    def telemetry(self) -> tuple[float, ...]:
        """The gains (ku, kq, ktheta), then the bias corrector's telemetry."""
        g = self.gains
        return (g.ku, g.kq, g.ktheta) + (self.adaptation.telemetry() if self.adaptation else ())


def from_settings(settings: ControllerSettings, adaptation, label: str) -> NDIController:
    """The registry's factory for ``ndi`` (controllers/registry.py)."""
    return NDIController(settings.gains, settings.inverse, settings.pitch_rate_feedback,  # type: ignore[arg-type]
                         adaptation=adaptation, name=label)
