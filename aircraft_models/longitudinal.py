"""The paper's 3-DOF longitudinal equations of motion, Eqs. 1-2, physical units.

.. math::

    \\dot U &= -W Q - g \\sin\\theta + \\frac{\\bar q S}{m}(C_L \\sin\\alpha - C_D\\cos\\alpha)
             + \\frac{T}{m}\\cos\\phi_T \\\\
    \\dot W &=  Q U + g \\cos\\theta + \\frac{\\bar q S}{m}(-C_L \\cos\\alpha - C_D\\sin\\alpha)
             - \\frac{T}{m}\\sin\\phi_T \\\\
    \\dot Q &= (\\bar q S \\bar c C_M - T d_T) / I_{yy}, \\qquad \\dot\\theta = Q

with :math:`\\alpha = \\arctan(W/U)`, :math:`\\bar q = \\rho V^2/2` and (Eq. 2)

.. math::

    C_L &= C_{L0} + C_{L\\alpha}\\alpha + C_{Lq}\\frac{Q\\bar c}{2V}
           + C_{L\\dot\\alpha}\\frac{\\dot\\alpha \\bar c}{2U_1} + C_{L\\delta_e}\\delta_e \\\\
    C_D &= C_{D0} + C_{DK}(C_{L0} + C_{L\\alpha}\\alpha)^2 \\\\
    C_M &= C_{M0} + C_{M\\alpha}\\alpha + C_{Mq}\\frac{Q\\bar c}{2V}
           + C_{M\\dot\\alpha}\\frac{\\dot\\alpha \\bar c}{2U_1} + C_{M\\delta_e}\\delta_e

Angles in radians. The alpha-dot terms make the equations implicit; they are
linear in alpha-dot, :math:`\\dot\\alpha = (U\\dot W - W\\dot U)/V^2`, so it is solved
exactly here rather than lagged. ``U1`` is the reference forward speed (the trim U).

This is the plant's truth model. The normalised control-affine form the
controllers use (Eqs. 6-7) lives in :mod:`aircraft_models.affine`; a test checks
that the two agree to round-off.
"""
from __future__ import annotations

import math

import numpy as np

from .aircraft import AircraftData
from .atmosphere import isa_density
from .jit import kernel

__all__ = ["LongitudinalDynamics", "N_PARAMS", "PARAMS", "derivatives_kernel", "engine_thrust_kernel"]

#: the plant constants, in the order :func:`derivatives_kernel` reads them (LongitudinalDynamics.p)
PARAMS = ("g", "m", "iyy", "S", "cbar", "dT", "cos_phiT", "sin_phiT", "rho", "U1",
          "CL0", "CLa", "CLad", "CLq", "CLde", "Cm0", "Cma", "Cmad", "Cmq", "Cmde", "CD0", "CDK",
          "thrust_scale", "elevator_scale", "cm_alpha_scale", "u_wind", "w_wind", "CDa", "CmdeT", "T_U",
          "Cma2")
N_PARAMS = len(PARAMS)


@kernel
def derivatives_kernel(p, U, W, Q, theta, de, T):
    """Eqs. 1-2: (Udot, Wdot, Qdot, thetadot) for surface ``de`` (rad), engine thrust ``T`` (lbf, the
    propeller's, before a thrust failure's factor); ``p`` the float array of :data:`PARAMS` (failure
    factors and wind included)."""
    (g, m, iyy, S, cbar, dT, cos_phiT, sin_phiT, rho, U1, CL0, CLa, CLad, CLq, CLde, Cm0, Cma, Cmad, Cmq,
     Cmde, CD0, CDK, thrust_scale, elevator_scale, cm_alpha_scale) = (
        p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12], p[13], p[14],
        p[15], p[16], p[17], p[18], p[19], p[20], p[21], p[22], p[23], p[24])
    Ui, Wi = U, W  # inertial, for the kinematic terms
    U = U - p[25]  # air-relative from here on (exactly U, W without wind)
    W = W - p[26]
    V2 = U * U + W * W
    V = math.sqrt(V2)
    alpha = math.atan2(W, U)
    sa, ca = math.sin(alpha), math.cos(alpha)
    qS_m = 0.5 * rho * V2 * S / m
    # prop wash (CmdeT, 0 in the paper's model) follows the propeller's thrust; a thrust failure removes
    # net thrust downstream of it (the JSBSim plant's failure does the same, aircraft_models/jsbsim/failures.py)
    Cmde = Cmde + p[28] * T / (qS_m * m)
    T = T * thrust_scale
    de = de * elevator_scale
    qhat = Q * cbar / (2.0 * V)
    kad = cbar / (2.0 * U1)  # multiplies alpha-dot in CL and CM
    CLw = CL0 + CLa * alpha
    CL_static = CLw + CLq * qhat + CLde * de  # CL without the alpha-dot term
    CD = CD0 + p[27] * alpha + CDK * CLw * CLw
    # Udot, Wdot as a + b * alphadot
    aU = -Wi * Q - g * math.sin(theta) + qS_m * (CL_static * sa - CD * ca) + T * cos_phiT / m
    aW = Q * Ui + g * math.cos(theta) + qS_m * (-CL_static * ca - CD * sa) - T * sin_phiT / m
    bU = qS_m * CLad * kad * sa
    bW = -qS_m * CLad * kad * ca
    # alphadot = (U Wdot - W Udot) / V^2, solved for alphadot
    alphadot = (U * aW - W * aU) / (V2 - (U * bW - W * bU))
    Udot = aU + bU * alphadot
    Wdot = aW + bW * alphadot
    Cm = (Cm0 + Cma * cm_alpha_scale * alpha + p[30] * alpha * alpha + Cmq * qhat + Cmad * alphadot * kad
          + Cmde * de)
    Qdot = (0.5 * rho * V2 * S * cbar * Cm - T * dT) / iyy
    return Udot, Wdot, Qdot, Q


@kernel
def engine_thrust_kernel(p, T_engine, U):
    """The propeller's thrust (lbf) from the engine's lagged state ``T_engine`` (Eq. 41) at body speed
    ``U``: ``T_engine + T_U (U_air - U1)``, the steady thrust's speed dependence at a held throttle
    (``T_U``, 0 in the paper's model). At the trim's airspeed the two are equal."""
    return T_engine + p[29] * (U - p[25] - p[9])


def _param(i: int) -> property:
    return property(lambda self: float(self.p[i]), lambda self, v: self.p.__setitem__(i, v))


class LongitudinalDynamics:
    """Eqs. 1-2 for one aircraft at one altitude (:func:`derivatives_kernel`).

    ``thrust_scale``, ``elevator_scale`` and ``cm_alpha_scale`` are the plant-side
    failure factors (1 = healthy): the first multiplies the engine's thrust, the
    second the elevator's aerodynamic effect, the third the true Cm_alpha.
    ``u_wind``, ``w_wind`` (ft/s, body axes) are the wind: the aerodynamics
    (airspeed, alpha, qbar) use the air-relative velocity ``(U - u_wind, W - w_wind)``;
    alpha-dot is taken from the inertial accelerations (the wind is held over a step).
    ``CDa``, ``CmdeT``, ``Cma2`` and ``T_U`` go beyond the paper's model (0 there): a drag term linear in
    alpha, the prop wash on the elevator's power, the moment's curvature in alpha, and the steady thrust's
    change with airspeed at a held throttle (:func:`engine_thrust_kernel`, read at ``U1_fps``, the trim's).
    Every named constant is a view of one entry of the array ``p`` the kernel reads.
    """

    p: np.ndarray

    def __init__(self, aircraft: AircraftData, altitude_ft: float, U1_fps: float) -> None:
        self.p = np.zeros(N_PARAMS)
        a, geo = aircraft.aero, aircraft.geometry
        self.g = aircraft.mass.g_fps2
        self.m = aircraft.mass.mass_slug
        self.iyy = aircraft.mass.iyy_slugft2
        self.S, self.cbar, self.dT = geo.wing_area_ft2, geo.chord_ft, geo.thrust_offset_ft
        phi = math.radians(geo.thrust_angle_deg)
        self.cos_phiT, self.sin_phiT = math.cos(phi), math.sin(phi)
        self.rho = isa_density(altitude_ft)
        self.U1 = U1_fps
        self.CL0, self.CLa, self.CLad, self.CLq, self.CLde = a.CL0, a.CL_alpha, a.CL_alphadot, a.CL_q, a.CL_de
        self.Cm0, self.Cma, self.Cmad, self.Cmq, self.Cmde = a.Cm0, a.Cm_alpha, a.Cm_alphadot, a.Cm_q, a.Cm_de
        self.CD0, self.CDK, self.CDa, self.CmdeT, self.Cma2 = a.CD0, a.CDK, a.CD_alpha, a.Cm_de_thrust, a.Cm_alpha2
        prop = aircraft.propulsion
        self.T_U = prop.thrust_per_fps(U1_fps, altitude_ft) if prop is not None else 0.0
        self.thrust_scale = self.elevator_scale = self.cm_alpha_scale = 1.0
        self.u_wind = self.w_wind = 0.0

    def derivatives(self, U: float, W: float, Q: float, theta: float, de: float, T: float
                    ) -> tuple[float, float, float, float]:
        """(Udot, Wdot, Qdot, thetadot) for surface deflection ``de`` (rad) and engine thrust ``T`` (lbf)."""
        return derivatives_kernel(self.p, U, W, Q, theta, de, T)


for _i, _name in enumerate(PARAMS):
    setattr(LongitudinalDynamics, _name, _param(_i))
