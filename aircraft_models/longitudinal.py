"""The paper's 3-DOF longitudinal equations of motion, Eqs. (1)-(2), physical units.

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

from .aircraft import AircraftData
from .atmosphere import isa_density


class LongitudinalDynamics:
    """Eqs. (1)-(2) for one aircraft at one altitude, as a fast scalar function.

    ``thrust_scale``, ``elevator_scale`` and ``cm_alpha_scale`` are the plant-side
    failure factors (1 = healthy): the first multiplies the engine's thrust, the
    second the elevator's aerodynamic effect, the third the true Cm_alpha.
    ``u_wind``, ``w_wind`` (ft/s, body axes) are the wind: the aerodynamics
    (airspeed, alpha, qbar) use the air-relative velocity ``(U - u_wind, W - w_wind)``;
    alpha-dot is taken from the inertial accelerations (the wind is held over a step).
    """

    __slots__ = (
        "g", "m", "iyy", "S", "cbar", "dT", "cos_phiT", "sin_phiT", "rho", "U1",
        "CL0", "CLa", "CLad", "CLq", "CLde", "Cm0", "Cma", "Cmad", "Cmq", "Cmde", "CD0", "CDK",
        "thrust_scale", "elevator_scale", "cm_alpha_scale", "u_wind", "w_wind",
    )

    def __init__(self, aircraft: AircraftData, altitude_ft: float, U1_fps: float) -> None:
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
        self.CD0, self.CDK = a.CD0, a.CDK
        self.thrust_scale = self.elevator_scale = self.cm_alpha_scale = 1.0
        self.u_wind = self.w_wind = 0.0

    def derivatives(self, U: float, W: float, Q: float, theta: float, de: float, T: float
                    ) -> tuple[float, float, float, float]:
        """(Udot, Wdot, Qdot, thetadot) for surface deflection ``de`` (rad) and engine thrust ``T`` (lbf)."""
        Ui, Wi = U, W  # inertial, for the kinematic terms
        U = U - self.u_wind  # air-relative from here on (exactly U, W without wind)
        W = W - self.w_wind
        V2 = U * U + W * W
        V = math.sqrt(V2)
        alpha = math.atan2(W, U)
        sa, ca = math.sin(alpha), math.cos(alpha)
        qS_m = 0.5 * self.rho * V2 * self.S / self.m
        T = T * self.thrust_scale
        de = de * self.elevator_scale
        qhat = Q * self.cbar / (2.0 * V)
        kad = self.cbar / (2.0 * self.U1)  # multiplies alpha-dot in CL and CM
        CLw = self.CL0 + self.CLa * alpha
        CL_static = CLw + self.CLq * qhat + self.CLde * de  # CL without the alpha-dot term
        CD = self.CD0 + self.CDK * CLw * CLw
        # Udot, Wdot as a + b * alphadot
        aU = -Wi * Q - self.g * math.sin(theta) + qS_m * (CL_static * sa - CD * ca) + T * self.cos_phiT / self.m
        aW = Q * Ui + self.g * math.cos(theta) + qS_m * (-CL_static * ca - CD * sa) - T * self.sin_phiT / self.m
        bU = qS_m * self.CLad * kad * sa
        bW = -qS_m * self.CLad * kad * ca
        # alphadot = (U Wdot - W Udot) / V^2, solved for alphadot
        alphadot = (U * aW - W * aU) / (V2 - (U * bW - W * bU))
        Udot = aU + bU * alphadot
        Wdot = aW + bW * alphadot
        Cm = (self.Cm0 + self.Cma * self.cm_alpha_scale * alpha + self.Cmq * qhat
              + self.Cmad * alphadot * kad + self.Cmde * de)
        Qdot = (0.5 * self.rho * V2 * self.S * self.cbar * Cm - T * self.dT) / self.iyy
        return Udot, Wdot, Qdot, Q
