"""The normalised, control-affine longitudinal model of Eqs. 6-7: X' = F(X) + G(X) U.

The controllers (NDI's f_y/g_y of Eqs. 21 and 24, the SNAC critic's training and
optimal control, Eqs. 10-15) all use this form. With the paper's Omegas

.. math::

    \\Omega_1 = \\frac{\\rho S V^2}{2m},\\; \\Omega_2 = (C_{L0}+C_{L\\alpha}\\Omega_{10})^2,\\;
    \\Omega_3 = \\frac{\\rho S \\bar c V^2}{2 I_{yy}},\\;
    \\Omega_4 = C_{Mq}\\frac{Q\\bar c}{2V} + C_{M\\dot\\alpha}\\frac{\\dot\\alpha\\bar c}{2U_1}

    \\Omega_5 = C_L' \\sin\\Omega_{10} - C_{D0}\\cos\\Omega_{10},\\;
    \\Omega_6 = C_L' \\cos\\Omega_{10} + C_{D0}\\sin\\Omega_{10},\\;
    \\Omega_7 = \\frac{\\cos\\phi_T}{m},\\; \\Omega_8 = \\frac{\\sin\\phi_T}{m},\\;
    \\Omega_9 = \\frac{d_T}{I_{yy}},\\; \\Omega_{10} = \\alpha

where :math:`C_L' = C_{L0}+C_{L\\alpha}\\alpha + C_{Lq}Q\\bar c/2V + C_{L\\dot\\alpha}\\dot\\alpha\\bar c/2U_1`
is the lift without the elevator term. The printed Omega_6 drops the q and alpha-dot
lift terms that Omega_5 keeps; Eq. 2 has them in both, so they are kept in both
(docs/interpretation.md). The paper leaves alpha-dot as a signal; here it is
eliminated exactly (Eq. 1 is linear in it), which adds an alpha-dot share to
every row of F and G, so that F(X) + G(X)U equals the full plant to round-off.

Functions take an array namespace (``MATH`` for scalars in the closed loop,
``NUMPY`` for batches; the SNAC trainer passes torch's) so that this is the only
implementation of Eq. 6.
"""
from __future__ import annotations

import math
import types
from types import SimpleNamespace

import numpy as np

from .aircraft import AircraftData
from .atmosphere import isa_density
from .jit import kernel
from .normalisation import Normalisation

__all__ = ["AffineModel", "MATH", "NUMPY", "about_trim", "controllers_model", "fg_kernel", "fg_terms", "linearise",
           "pitch_beyond_kernel"]

MATH = SimpleNamespace(sin=math.sin, cos=math.cos, atan2=math.atan2, sqrt=math.sqrt)
NUMPY = SimpleNamespace(sin=np.sin, cos=np.cos, atan2=np.arctan2, sqrt=np.sqrt)


class AffineModel:
    """F(X), G(X) of Eq. 7 for one aircraft model about one trim.

    ``aircraft`` is the controller's model of the aircraft: a Cm_alpha estimate error
    is a model built from data with a changed Cm_alpha.
    """

    #: beyond Eq. 6 (:func:`controllers_model`, :func:`pitch_beyond_kernel`; 0 in the paper's model): the prop
    #: wash's elevator power per unit normalised thrust, and the moment's curvature in alpha (per rad^2)
    wash: float = 0.0
    cm_alpha2: float = 0.0

    def __init__(self, aircraft: AircraftData, norm: Normalisation) -> None:
        a, geo, ms = aircraft.aero, aircraft.geometry, aircraft.mass
        self.aircraft, self.norm = aircraft, norm
        tr = norm.trim
        self.Ut, self.Wt, self.Qt, self.tht = tr.state
        self.det, self.Tt = tr.controls
        self.Um, self.Wm, self.Qm, self.thm = norm.x_scale
        self.dem, self.Tm = norm.u_scale
        self.g = ms.g_fps2
        m, iyy = ms.mass_slug, ms.iyy_slugft2
        rho = isa_density(tr.altitude_ft)
        self.k1 = 0.5 * rho * geo.wing_area_ft2 / m  # Omega_1 / V^2
        self.k3 = 0.5 * rho * geo.wing_area_ft2 * geo.chord_ft / iyy  # Omega_3 / V^2
        phi = math.radians(geo.thrust_angle_deg)
        self.om7, self.om8, self.om9 = math.cos(phi) / m, math.sin(phi) / m, geo.thrust_offset_ft / iyy
        self.c2 = geo.chord_ft / 2.0
        self.kad = geo.chord_ft / (2.0 * self.Ut)  # c / (2 U1), U1 = trim U
        self.a = a
        #: the constants of Eq. 6, in the order :func:`fg_terms` reads them
        self.c = tuple(float(v) for v in (
            self.Ut, self.Wt, self.Qt, self.tht, self.det, self.Tt, self.Um, self.Wm, self.Qm, self.thm,
            self.dem, self.Tm, self.g, self.k1, self.k3, self.om7, self.om8, self.om9, self.c2, self.kad,
            a.CL0, a.CL_alpha, a.CL_q, a.CL_de, a.CL_alphadot, a.CD0, a.CDK,
            a.Cm0, a.Cm_alpha, a.Cm_q, a.Cm_de, a.Cm_alphadot))

    def fg(self, x1, x2, x3, x4, xp=MATH):
        """Return F as ``(f1, f2, f3, f4)`` and G as ``((g11, g12), ..., (g41, g42))``: :func:`fg_terms`.

        Inputs are scalars (``xp=MATH``: the compiled kernel) or equally shaped arrays (``xp=NUMPY``
        or torch's namespace: the same function body run with that namespace's functions).
        """
        if xp is MATH:
            return fg_kernel(self.c, x1, x2, x3, x4)
        return _fg_for(xp)(self.c, x1, x2, x3, x4)

    def xdot(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """X' = F(X) + G(X) U for arrays ``X`` (..., 4) and ``U`` (..., 2): Eq. 7."""
        X, U = np.asarray(X, float), np.asarray(U, float)
        F, G = self.fg(X[..., 0], X[..., 1], X[..., 2], X[..., 3], NUMPY)
        return np.stack([F[i] + G[i][0] * U[..., 0] + G[i][1] * U[..., 1] for i in range(4)], axis=-1)


def about_trim(aircraft: AircraftData, trim) -> AircraftData:
    """The aircraft's terms beyond Eq. 2 folded into Eq. 2's own coefficients at ``trim`` (a
    :class:`~aircraft_models.trim.TrimPoint`), so that Eqs. 6-7 keep the paper's form: the prop wash's
    elevator power at the trim's thrust coefficient, the linear-in-alpha drag as the polar with the same
    value and slope at the trim's lift, the moment's curvature as its tangent. What the fold leaves out
    goes to the inversion (:func:`pitch_beyond_kernel`); the propeller's speed term is the plant's (the
    controllers command thrust). The paper's model (no such terms) is returned unchanged."""
    a = aircraft.aero
    if a.CD_alpha == 0.0 and a.Cm_de_thrust == 0.0 and a.Cm_alpha2 == 0.0:
        return aircraft
    qS = 0.5 * isa_density(trim.altitude_ft) * trim.airspeed_fps ** 2 * aircraft.geometry.wing_area_ft2
    w = a.CL0 + a.CL_alpha * trim.alpha  # the polar's lift at the trim
    CDK = a.CDK + a.CD_alpha / (2.0 * a.CL_alpha * w)  # d CD / d w matched at w
    CD = a.CD0 + a.CD_alpha * trim.alpha + a.CDK * w * w
    al = trim.alpha  # the moment's curvature as its tangent at the trim
    aero = a.model_copy(update={"Cm_de": a.Cm_de + a.Cm_de_thrust * trim.controls.thrust / qS,
                                "CD0": CD - CDK * w * w, "CDK": CDK, "CD_alpha": 0.0, "Cm_de_thrust": 0.0,
                                "Cm0": a.Cm0 - a.Cm_alpha2 * al * al, "Cm_alpha": a.Cm_alpha + 2.0 * a.Cm_alpha2 * al,
                                "Cm_alpha2": 0.0})
    return aircraft.model_copy(update={"aero": aero})


@kernel
def pitch_beyond_kernel(c, x1, x2, wash, cm_alpha2, thrust):
    """Beyond Eq. 6 (``c`` :attr:`AffineModel.c`; both 0 in the paper's model), the x3' an identified
    aircraft's pitch adds to Eq. 6's folded form (:func:`about_trim`): ``(f, k)``, the state's part and the
    part per radian of elevator. ``f``: the moment's curvature beyond its tangent at the trim,
    ``Omega_3 Cm_alpha2 (alpha - alpha_t)^2 / Q_max``. ``k``: the prop wash at the propeller's ``thrust``
    (lbf) beyond Eq. 6's elevator power (the trim's thrust coefficient, growing with qbar as if the thrust
    did), ``wash (T - T_t V^2 / V_t^2) / T_s``."""
    if wash == 0.0 and cm_alpha2 == 0.0:  # the paper's model: nothing beyond Eq. 6, and two atan2 a call saved
        return 0.0, 0.0
    U, W = c[0] + x1 * c[6], c[1] + x2 * c[7]
    V2 = U * U + W * W
    da = math.atan2(W, U) - math.atan2(c[1], c[0])
    return c[14] * V2 * cm_alpha2 * da * da / c[8], wash * (thrust - c[5] * V2 / (c[0] * c[0] + c[1] * c[1])) / c[11]


def controllers_model(aircraft: AircraftData, norm: Normalisation) -> AffineModel:
    """The controllers' model of ``aircraft`` about ``norm``'s trim: Eq. 7 of :func:`about_trim`'s
    coefficients, and what Eq. 6's form leaves out (the prop wash's change with thrust, the moment's
    curvature off the trim), for the inversion and the corrector (:attr:`AffineModel.wash`, ``cm_alpha2``,
    :func:`pitch_beyond_kernel`; 0 in the paper's model)."""
    model = AffineModel(about_trim(aircraft, norm.trim), norm)
    a = aircraft.aero
    # Qdot gains cbar Cm_de_thrust T de / Iyy (T/(qbar S) times qbar S cbar / Iyy): per u2 and rad, over Q_max
    model.wash = (aircraft.geometry.chord_ft * a.Cm_de_thrust * norm.u_scale[1]
                  / (aircraft.mass.iyy_slugft2 * norm.x_scale[2]))
    model.cm_alpha2 = a.Cm_alpha2
    return model


def linearise(model: AffineModel, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """A = d(F + G U)/dX and B = G at X = 0, U = 0 of Eq. 7, by central differences.

    F is smooth: truncation O(h^2) is negligible, round-off about 1e-9 relative.
    """
    zero_u = np.zeros(2)
    A = np.empty((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        A[:, j] = (model.xdot(e, zero_u) - model.xdot(-e, zero_u)) / (2.0 * h)
    _, G = model.fg(0.0, 0.0, 0.0, 0.0)
    return A, np.array(G, dtype=float)


def fg_terms(c, x1, x2, x3, x4):
    """Eqs. 6-7: F(X) and G(X) from the model constants ``c`` (:attr:`AffineModel.c`).

    The one implementation of Eq. 6. ``sqrt``, ``atan2``, ``sin``, ``cos`` are this module's
    globals (``math``'s): compiled as :data:`fg_kernel`; :func:`_fg_for` runs the same body with
    numpy's or torch's functions for arrays.
    """
    (Ut, Wt, Qt, tht, de_t, T_t, Um, Wm, Qm, thm, dem, Tm, g, k1, k3, om7, om8, om9, c2, kad,
     CL0, CL_alpha, CL_q, CL_de, CL_alphadot, CD0, CDK, Cm0, Cm_alpha, Cm_q, Cm_de, Cm_alphadot) = c
    U = Ut + x1 * Um
    W = Wt + x2 * Wm
    Q = Qt + x3 * Qm
    th = tht + x4 * thm
    V2 = U * U + W * W
    V = sqrt(V2)
    al = atan2(W, U)  # Omega_10
    sa, ca = sin(al), cos(al)
    om1, om3 = k1 * V2, k3 * V2
    CLw = CL0 + CL_alpha * al
    om2 = CLw * CLw
    qhat = Q * c2 / V
    CLp = CLw + CL_q * qhat  # C_L' without its alpha-dot share
    om5 = CLp * sa - CD0 * ca
    om6 = CLp * ca + CD0 * sa
    om4 = Cm_q * qhat
    # Eq. 6 at U = 0 (controls at trim), alpha-dot terms split off
    f1 = (-W * Q - g * sin(th) + om1 * (om5 - CDK * om2 * ca + CL_de * de_t * sa) + om7 * T_t) / Um
    f2 = (U * Q + g * cos(th) - om1 * (om6 + CDK * om2 * sa + CL_de * de_t * ca) - om8 * T_t) / Wm
    f3 = (om3 * (Cm0 + Cm_alpha * al + om4 + Cm_de * de_t) - om9 * T_t) / Qm
    f4 = Q / thm
    g11 = om1 * CL_de * dem * sa / Um
    g12 = om7 * Tm / Um
    g21 = -om1 * CL_de * dem * ca / Wm
    g22 = -om8 * Tm / Wm
    g31 = om3 * Cm_de * dem / Qm
    g32 = -Tm * om9 / Qm
    # alpha-dot = kU x1' + kW x2' and x_i' gains s_i * alpha-dot; solve for alpha-dot
    kU, kW = -W * Um / V2, U * Wm / V2
    s1 = om1 * CL_alphadot * kad * sa / Um
    s2 = -om1 * CL_alphadot * kad * ca / Wm
    s3 = om3 * Cm_alphadot * kad / Qm
    inv = 1.0 / (1.0 - kU * s1 - kW * s2)
    ad_f = (kU * f1 + kW * f2) * inv
    ad_g1 = (kU * g11 + kW * g21) * inv
    ad_g2 = (kU * g12 + kW * g22) * inv
    zero = x1 * 0.0
    F = (f1 + s1 * ad_f, f2 + s2 * ad_f, f3 + s3 * ad_f, f4)
    G = ((g11 + s1 * ad_g1, g12 + s1 * ad_g2),
         (g21 + s2 * ad_g1, g22 + s2 * ad_g2),
         (g31 + s3 * ad_g1, g32 + s3 * ad_g2),
         (zero, zero))
    return F, G


sqrt, atan2, sin, cos = math.sqrt, math.atan2, math.sin, math.cos
fg_kernel = kernel(fg_terms)
_VARIANTS: dict[int, object] = {}


def _fg_for(xp):
    """:func:`fg_terms` with ``xp``'s sqrt/atan2/sin/cos (numpy or torch arrays)."""
    fn = _VARIANTS.get(id(xp))
    if fn is None:
        env = dict(globals(), sqrt=xp.sqrt, atan2=xp.atan2, sin=xp.sin, cos=xp.cos)
        fn = _VARIANTS[id(xp)] = types.FunctionType(fg_terms.__code__, env, "fg_terms")
    return fn
