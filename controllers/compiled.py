"""One control step of NDI / SNAC-NDI (with either bias corrector), or of the SNAC regulator or the LQR
baseline, compiled: the controller of both compiled loops through their one control step,
:func:`harness.loop.step.control_step_kernel` (:mod:`harness.loop.fastloop` on the analytic plant,
:mod:`harness.loop.jsbloop` on JSBSim).

:func:`step_kernel` is :meth:`controllers.ndi.NDIController.update` as one call: the
same equation kernels (Eq. 5 normalisation, Eqs. 20/23/34 pseudo-controls, Eqs. 26-32 gain selection
and the SNAC reference model of Eq. 14, Eqs. 38-39 bias correctors, Eqs. 22/25 or 33 inversion) in the
order :meth:`controllers.ndi.NDIController.update` calls them. Its state lives in one float array
(``ST_*`` indices) and its constants in another (``CP_*``), built from a reset controller by
:func:`prepare`, so a step creates no object and builds no dictionary. The regulators are
:meth:`controllers.snac.SNACController.update` (Eq. 5, the critic, Eq. 14 on the controllers' model,
Eq. 9) and :meth:`controllers.snac.LQRController.update` (U = -K X) in the same kernel, by their mode codes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aircraft_models.actuators import elevator_model_kernel, servo_substeps
from aircraft_models.affine import AffineModel, fg_kernel
from aircraft_models.jit import inline_kernel, kernel
from aircraft_models.normalisation import normalised_state_kernel

from .bias_corrector import (
    AchievedControlsCorrector,
    CommandedControlsCorrector,
    DesiredAccelerationCorrector,
    apply_bias_kernel,
    desired_update_kernel,
    engine_model_kernel,
    model_error_update_kernel,
)
from .ndi import (
    NDIController,
    NDIInversion,
    invert_approximate_kernel,
    invert_exact_kernel,
    pseudo_controls_kernel,
)
from .snac import LQRController, SNACController, critic_kernel, critic_scratch, eq14
from .snac_ndi import SNACNDIController, advance_model_kernel, select_gains_kernel, snac_rates_kernel

# the state array: gains, gain rejections, the SNAC reference model, the last reference, the last
# normalised and physical commands, the bias corrector's weights, errors, engine model and last desired,
# its elevator model (rate limiter output, surface, surface rate), and the SNAC regulator's last costate
(ST_KU, ST_KQ, ST_KTH, ST_REJ, ST_XM0, ST_XM1, ST_XM2, ST_XM3, ST_REF_U, ST_REF_TH, ST_U1, ST_U2, ST_CMD_DE,
 ST_CMD_T, ST_HAVE_CMD, ST_W_U, ST_W_Q, ST_E_U, ST_E_Q, ST_THRUST_M, ST_LAST_U, ST_LAST_Q, ST_HAVE_LAST,
 ST_DE_LIM, ST_DE_M, ST_DE_RATE, ST_STAGE_M, ST_LAM0, ST_LAM1, ST_LAM2, ST_LAM3, N_ST) = range(32)
# the constants (the actuators' as the controllers' model knows them: the engine, then the elevator chain)
(CP_EQ23, CP_EXACT, CP_MODE, CP_R1, CP_R2, CP_LIM, CP_CLIP, CP_F_KU, CP_F_KQ, CP_F_KTH, CP_ABC, CP_ETA_U,
 CP_ETA_Q, CP_SIGMA, CP_WMAX_U, CP_WMAX_Q, CP_TRIM_DE, CP_TRIM_T, CP_US0, CP_US1, CP_Y2DOT_TRIM, CP_Q_OVER_TH,
 CP_T_MIN, CP_T_MAX, CP_INV_TAU, CP_RATE, CP_WN, CP_WN2, CP_TZW, CP_DE_MIN, CP_DE_MAX, CP_TWO_STAGE, CP_K,
 N_CP) = (*range(33), 41)  # CP_K: the LQR gain K (2 x 4, row-major), 8 constants
#: the bias correctors' codes in ``cp[CP_ABC]`` (0: none)
ABC_CODES = {AchievedControlsCorrector: 1, DesiredAccelerationCorrector: 2, CommandedControlsCorrector: 3}
#: SNAC-NDI's reference-model readings (0: plain NDI, constant gains)
MODES = {"commanded": 1, "offset": 2, "sensed": 3}
#: the regulators' codes in ``cp[CP_MODE]``: the SNAC regulator (Eq. 14) and the LQR baseline (U = -K X)
SNAC_MODE, LQR_MODE = 4, 5
#: the sizes of :class:`CompiledController`'s arrays, for a loop that packs them: the model (Eq. 6's 32
#: constants, then the approximate inverse's 22), the trim (U, W, Q, theta), the scales, the SNAC
#: reference model's Eq. 6 constants, the critic's Rc, and one step's commanded equilibrium
N_MODEL_C, N_APPROX = 32, 22
N_MODEL = N_MODEL_C + N_APPROX + 2  # and the pitch beyond Eq. 6 (AffineModel.wash, .cm_alpha2)
M_WASH, M_CM_ALPHA2 = N_MODEL - 2, N_MODEL - 1  # where they are in the model row
N_TRIM4, N_XS, N_SNAC_C, N_RC, N_EQ = 4, 4, N_MODEL_C, 2, 4


@dataclass
class CompiledController:
    """A reset NDI/SNAC-NDI controller, or SNAC/LQR regulator, as :func:`step_kernel`'s arrays.

    ``model`` holds the controllers' model as the kernel reads it: the 32 constants of Eq. 6
    (:attr:`AffineModel.c`), then the 22 of the approximate inverse and the pitch beyond Eq. 6
    (:attr:`AffineModel.wash`, ``cm_alpha2``; :data:`M_WASH`, :data:`M_CM_ALPHA2`); :meth:`set_model` rewrites it
    when a model-error failure falls due (the SNAC reference model stays nominal, as in the class).
    """

    cp: np.ndarray
    state: np.ndarray
    model: np.ndarray
    trim4: np.ndarray
    xs: np.ndarray
    snac_c: np.ndarray
    flat: np.ndarray
    shapes: np.ndarray
    rc: np.ndarray
    telemetry_names: tuple[str, ...]
    inverse: str
    pitch_rate_feedback: str
    commanded_equilibrium: object  # Reference -> normalised steady state (SNAC-NDI), or None

    def set_model(self, model: AffineModel) -> None:
        """A model-error failure: the controllers' model from now on."""
        self.model[:] = self.model_row(model)

    def model_row(self, model: AffineModel) -> np.ndarray:
        """``model`` as :attr:`model` holds it, for this controller's inverse and pitch-rate feedback."""
        return model_row(model, self.inverse, self.pitch_rate_feedback)


def model_row(model: AffineModel, inverse: str, prf: str) -> np.ndarray:
    """The controllers' model as :func:`step_kernel` reads it (:attr:`CompiledController.model`)."""
    return _inversion_row(NDIInversion(model, inverse, prf))  # type: ignore[arg-type]


def _inversion_row(inv: NDIInversion) -> np.ndarray:
    """:func:`model_row` of the model ``inv`` inverts, from ``inv`` itself (a reset controller's, not a second
    inversion of its model)."""
    m = inv.model
    return np.array([*m.c, *inv.approx, m.wash, m.cm_alpha2], dtype=float)


def prepare(controller) -> CompiledController | None:
    """The arrays of a reset controller (after ``reset``, and after any model change due at the start),
    or None for a controller :func:`step_kernel` does not fly exactly."""
    if type(controller) in (SNACController, LQRController):
        return _prepare_regulator(controller)
    if type(controller) not in (NDIController, SNACNDIController):
        return None
    ad = controller.adaptation
    if ad is not None and type(ad) not in ABC_CODES:
        return None
    inv: NDIInversion = controller.inversion
    snac = type(controller) is SNACNDIController
    cp = np.zeros(N_CP)
    cp[[CP_EQ23, CP_EXACT, CP_MODE]] = (inv.pitch_rate_feedback == "eq23", inv.inverse == "exact",
                                        MODES[controller.reference_model] if snac else 0)
    cp[[CP_TRIM_DE, CP_TRIM_T, CP_US0, CP_US1, CP_Y2DOT_TRIM, CP_Q_OVER_TH]] = (
        inv.trim_controls.elevator, inv.trim_controls.thrust, inv.us[0], inv.us[1], inv.y2dot_trim, inv.q_over_th)
    st = np.zeros(N_ST)
    g = controller.gains
    st[[ST_KU, ST_KQ, ST_KTH]] = g.ku, g.kq, g.ktheta
    st[[ST_REF_U, ST_REF_TH, ST_THRUST_M, ST_DE_M]] = np.nan
    st[[ST_CMD_DE, ST_CMD_T]] = inv.trim_controls.elevator, inv.trim_controls.thrust
    if snac:
        f = controller.floor
        cp[[CP_R1, CP_R2, CP_LIM, CP_CLIP, CP_F_KU, CP_F_KQ, CP_F_KTH]] = (
            controller.r1, controller.r2, controller.max_change, controller.rule == "clip", f.ku, f.kq, f.ktheta)
        critic = controller.critic
        snac_c, flat, shapes, rc = (np.array(controller.snac_model.c, dtype=float), critic.flat, critic.shapes,
                                    np.array(critic.rc, dtype=float))
        equilibrium = controller.commanded_equilibrium
    else:
        snac_c, flat, shapes, rc = np.zeros(N_SNAC_C), np.zeros(1), np.zeros((0, 2), np.int64), np.ones(N_RC)
        equilibrium = None
    if ad is not None:
        abc = ABC_CODES[type(ad)]
        cp[[CP_ABC, CP_ETA_U, CP_ETA_Q, CP_SIGMA]] = abc, ad.eta_u, ad.eta_q, ad.sigma
        if abc != 2:
            a = ad.act
            cp[[CP_WMAX_U, CP_WMAX_Q, CP_T_MIN, CP_T_MAX, CP_INV_TAU, CP_TWO_STAGE]] = (*ad.w_max, a.T_min, a.T_max,
                                                                                      a.inv_tau, a.two_stage)
            cp[[CP_RATE, CP_WN, CP_WN2, CP_TZW, CP_DE_MIN, CP_DE_MAX]] = (a.rate, a.wn, a.wn2, a.two_zeta_wn, a.de_min,
                                                                          a.de_max)
    return CompiledController(cp, st, _inversion_row(inv),
                              np.array(inv.trim4, dtype=float), np.array(inv.xs, dtype=float), snac_c, flat, shapes,
                              rc, tuple(controller.telemetry_names), inv.inverse, inv.pitch_rate_feedback,
                              equilibrium)


#: the regulators' model row is read only for Eq. 14's G (its first 32 constants); the inverse named for
#: :func:`model_row` is any, its approximate constants are never read
_REGULATOR_INVERSE, _REGULATOR_PRF = "exact", "eq23"


def _prepare_regulator(controller: SNACController | LQRController) -> CompiledController:
    """The arrays of a reset SNAC regulator or LQR baseline: its normalisation's trim and scales, and the
    critic (SNAC: Eq. 14 on the controllers' model, which a model-error failure replaces) or the gain K
    (LQR: designed at reset, kept through a model change, which changes only its normalisation: the
    harness's erroneous models keep the healthy one's, as for NDI)."""
    snac = type(controller) is SNACController
    norm = controller.model.norm if isinstance(controller, SNACController) else controller.norm
    tr, tc = norm.trim.state, norm.trim.controls
    cp = np.zeros(N_CP)
    cp[CP_MODE] = SNAC_MODE if snac else LQR_MODE
    cp[[CP_TRIM_DE, CP_TRIM_T, CP_US0, CP_US1]] = tc.elevator, tc.thrust, *map(float, norm.u_scale)
    st = np.zeros(N_ST)
    st[[ST_CMD_DE, ST_CMD_T]] = tc.elevator, tc.thrust
    if isinstance(controller, SNACController):
        critic = controller.critic
        model = model_row(controller.model, _REGULATOR_INVERSE, _REGULATOR_PRF)
        flat, shapes, rc = critic.flat, critic.shapes, np.array(critic.rc, dtype=float)
    else:
        cp[CP_K:CP_K + 8] = np.asarray(controller.K, dtype=float).ravel()
        model, flat, shapes, rc = np.zeros(N_MODEL), np.zeros(1), np.zeros((0, 2), np.int64), np.ones(N_RC)
    return CompiledController(cp, st, model, np.array([tr.U, tr.W, tr.Q, tr.theta], dtype=float),
                              np.array(norm.x_scale, dtype=float), np.zeros(N_SNAC_C), flat, shapes, rc,
                              tuple(controller.telemetry_names), _REGULATOR_INVERSE, _REGULATOR_PRF, None)


def commanded_equilibria(cc: CompiledController, refs: np.ndarray) -> np.ndarray | None:
    """SNAC-NDI's normalised commanded equilibrium at every step of the references ``refs`` (n, 2) (zeros
    for a controller that reads none), or None when a command has no steady state: the Python loop then
    reports the controller's failure at its time."""
    from .base import Reference

    eq = np.zeros((len(refs), N_EQ))
    if int(cc.cp[CP_MODE]) not in (1, 3):
        return eq
    seen: dict = {}
    try:
        for k in [0, *np.flatnonzero(np.any(refs[1:] != refs[:-1], axis=1)) + 1]:  # at each new reference
            r = Reference(*refs[k].tolist())
            if r not in seen:
                seen[r] = cc.commanded_equilibrium(r)  # type: ignore[operator]
            eq[k:] = seen[r]
    except (ArithmeticError, ValueError):
        return None
    return eq


@kernel
def step_kernel(cp, st, m, trim4, xs, snac_c, flat, shapes, rc, eq, U, W, Q, th, Udot, Qdot, de_a, T_a, rU, rth,
                first, dt):
    """One :meth:`NDIController.update` (or SNAC-NDI's, with its corrector): the physical command
    (elevator rad, thrust lbf) for the sensed state, accelerations and achieved controls, and the
    reference (rU ft/s, rth rad); ``eq`` the normalised commanded equilibrium of SNAC-NDI's reference
    model (modes commanded and sensed), ``first`` the run's first step. Updates ``st``.

    The regulators (:data:`SNAC_MODE`, :data:`LQR_MODE`) are :meth:`controllers.snac.SNACController.update`
    and :meth:`controllers.snac.LQRController.update`: the reference is not used."""
    mode, abc = int(cp[CP_MODE]), int(cp[CP_ABC])
    cc = (m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10], m[11], m[12], m[13], m[14], m[15],
          m[16], m[17], m[18], m[19], m[20], m[21], m[22], m[23], m[24], m[25], m[26], m[27], m[28], m[29], m[30],
          m[31])
    x1, x2, x3, x4 = normalised_state_kernel(trim4, xs, U, W, Q, th)  # Eq. 5
    if mode >= SNAC_MODE:
        if mode == SNAC_MODE:  # Eq. 14 on the controllers' model
            _, G = fg_kernel(cc, x1, x2, x3, x4)
            lam = critic_kernel(flat, shapes, x1, x2, x3, x4)
            st[ST_LAM0], st[ST_LAM1], st[ST_LAM2], st[ST_LAM3] = lam
            u1, u2 = eq14(G, lam, (rc[0], rc[1]))
        else:  # U = -K X, summed in LQRController.update's order
            u1 = -(cp[CP_K] * x1 + cp[CP_K + 1] * x2 + cp[CP_K + 2] * x3 + cp[CP_K + 3] * x4)
            u2 = -(cp[CP_K + 4] * x1 + cp[CP_K + 5] * x2 + cp[CP_K + 6] * x3 + cp[CP_K + 7] * x4)
        return _command(cp, st, u1, u2)
    eq23, exact = cp[CP_EQ23] != 0.0, cp[CP_EXACT] != 0.0
    ku, kq, kth = st[ST_KU], st[ST_KQ], st[ST_KTH]
    # NDI: gains, pseudo-controls (Eqs. 20, 23/34)
    e1 = x1 - (rU - trim4[0]) / xs[0]
    e2 = x4 - (rth - trim4[3]) / xs[3]
    if mode != 0:
        new_command = not (rU == st[ST_REF_U] and rth == st[ST_REF_TH])
        st[ST_REF_U], st[ST_REF_TH] = rU, rth
        if mode == 3:
            st[ST_XM0], st[ST_XM1], st[ST_XM2], st[ST_XM3] = x1 - eq[0], x2 - eq[1], x3 - eq[2], x4 - eq[3]
        elif new_command and mode == 2:
            st[ST_XM0], st[ST_XM1], st[ST_XM2], st[ST_XM3] = e1, x2, x3, e2
        elif new_command:
            if first and abs(e1 - x1) < 1e-12 and abs(e2 - x4) < 1e-12:
                st[ST_XM0], st[ST_XM1], st[ST_XM2], st[ST_XM3] = x1, x2, x3, x4
            else:
                st[ST_XM0], st[ST_XM1], st[ST_XM2], st[ST_XM3] = eq[0], eq[1], eq[2], eq[3]
        xm0, xm1, xm2, xm3 = st[ST_XM0], st[ST_XM1], st[ST_XM2], st[ST_XM3]
        sc = (snac_c[0], snac_c[1], snac_c[2], snac_c[3], snac_c[4], snac_c[5], snac_c[6], snac_c[7], snac_c[8],
              snac_c[9], snac_c[10], snac_c[11], snac_c[12], snac_c[13], snac_c[14], snac_c[15], snac_c[16],
              snac_c[17], snac_c[18], snac_c[19], snac_c[20], snac_c[21], snac_c[22], snac_c[23], snac_c[24],
              snac_c[25], snac_c[26], snac_c[27], snac_c[28], snac_c[29], snac_c[30], snac_c[31])
        rct = (rc[0], rc[1])
        buf = np.empty(critic_scratch(shapes))  # the critic's room, one for both of its calls
        xd = snac_rates_kernel(sc, flat, shapes, rct, xm0, xm1, xm2, xm3, buf)
        q_over_th = cp[CP_Q_OVER_TH]
        s = xm2 * q_over_th if eq23 else xm2
        ku, kq, kth, rej = select_gains_kernel(ku, kq, kth, xm0, xd[0], s, xm3, xd[2] * q_over_th,
                                               cp[CP_R1], cp[CP_R2], cp[CP_LIM], cp[CP_CLIP] != 0.0,
                                               cp[CP_F_KU], cp[CP_F_KQ], cp[CP_F_KTH])
        st[ST_KU], st[ST_KQ], st[ST_KTH] = ku, kq, kth
        st[ST_REJ] += rej
        if mode != 3:
            a1, a2, a3, a4 = advance_model_kernel(sc, flat, shapes, rct, xm0, xm1, xm2, xm3,
                                                  xd[0], xd[1], xd[2], xd[3], dt, buf)
            st[ST_XM0], st[ST_XM1], st[ST_XM2], st[ST_XM3] = a1, a2, a3, a4
    nu1, nu3 = pseudo_controls_kernel(ku, kq, kth, x3, e1, e2, cp[CP_Y2DOT_TRIM], cp[CP_Q_OVER_TH], eq23)
    have_cmd = st[ST_HAVE_CMD] != 0.0
    # the bias corrector (Eqs. 38-39)
    if abc == 1 or abc == 3:
        if math.isnan(st[ST_THRUST_M]) or not have_cmd:
            st[ST_THRUST_M] = st[ST_STAGE_M] = T_a
        else:
            st[ST_THRUST_M], st[ST_STAGE_M] = engine_model_kernel(
                st[ST_THRUST_M], st[ST_STAGE_M], min(max(st[ST_CMD_T], cp[CP_T_MIN]), cp[CP_T_MAX]), dt,
                cp[CP_INV_TAU], cp[CP_TWO_STAGE] != 0.0)
        de_model = de_a  # achieved controls (1): the sensed surface
        if abc == 3:  # commanded controls: the last command through the elevator chain the model knows
            if math.isnan(st[ST_DE_M]) or not have_cmd:
                st[ST_DE_LIM], st[ST_DE_M], st[ST_DE_RATE] = de_a, de_a, 0.0
            else:
                st[ST_DE_LIM], st[ST_DE_M], st[ST_DE_RATE] = elevator_model_kernel(
                    st[ST_DE_LIM], st[ST_DE_M], st[ST_DE_RATE], st[ST_CMD_DE], dt, servo_substeps(dt, cp[CP_WN]),
                    cp[CP_RATE], cp[CP_WN2], cp[CP_TZW], cp[CP_DE_MIN], cp[CP_DE_MAX])
            de_model = st[ST_DE_M]
        if math.isfinite(Udot) and have_cmd:
            w_u, w_q, e_u, e_q = model_error_update_kernel(
                cc, (trim4[0], trim4[1], trim4[2], trim4[3]), (xs[0], xs[1], xs[2], xs[3]),
                (cp[CP_TRIM_DE], cp[CP_TRIM_T]), (cp[CP_US0], cp[CP_US1]), st[ST_W_U], st[ST_W_Q], x1, x2, x3, x4,
                de_model, st[ST_THRUST_M], Udot, Qdot, cp[CP_SIGMA], cp[CP_ETA_U], cp[CP_ETA_Q], cp[CP_WMAX_U],
                cp[CP_WMAX_Q], m[M_WASH], m[M_CM_ALPHA2], T_a)
            st[ST_W_U], st[ST_W_Q], st[ST_E_U], st[ST_E_Q] = w_u, w_q, e_u, e_q
        nu1, nu3 = apply_bias_kernel(nu1, nu3, xs[0], xs[2], st[ST_W_U], st[ST_W_Q])
    elif abc == 2:
        if st[ST_HAVE_LAST] != 0.0 and math.isfinite(Udot):
            st[ST_W_U], st[ST_W_Q] = desired_update_kernel(st[ST_W_U], st[ST_W_Q], st[ST_LAST_U], st[ST_LAST_Q],
                                                           Udot, Qdot, cp[CP_SIGMA], cp[CP_ETA_U], cp[CP_ETA_Q])
        st[ST_LAST_U], st[ST_LAST_Q], st[ST_HAVE_LAST] = nu1 * xs[0], math.degrees(nu3 * xs[2]), 1.0
        nu1, nu3 = apply_bias_kernel(nu1, nu3, xs[0], xs[2], st[ST_W_U], st[ST_W_Q])
    # inversion (Eqs. 22, 25 or 33) and the physical command
    if exact:
        u1, u2 = invert_exact_kernel(cc, x1, x2, x3, x4, nu1, nu3, st[ST_U1], m[M_WASH], m[M_CM_ALPHA2], T_a)
    else:
        ak = (m[32], m[33], m[34], m[35], m[36], m[37], m[38], m[39], m[40], m[41], m[42], m[43], m[44], m[45],
              m[46], m[47], m[48], m[49], m[50], m[51], m[52], m[53])
        u1, u2 = invert_approximate_kernel(ak, U, W, Q, th, nu1 * xs[0], nu3 * xs[2])
    return _command(cp, st, u1, u2)


@inline_kernel
def _command(cp, st, u1, u2):
    """The physical command (elevator rad, thrust lbf) of the normalised controls (u1, u2) about the trim,
    kept in ``st`` as the step's last."""
    st[ST_U1], st[ST_U2] = u1, u2
    cmd_de, cmd_T = cp[CP_TRIM_DE] + u1 * cp[CP_US0], cp[CP_TRIM_T] + u2 * cp[CP_US1]
    st[ST_CMD_DE], st[ST_CMD_T], st[ST_HAVE_CMD] = cmd_de, cmd_T, 1.0
    return cmd_de, cmd_T


@kernel
def telemetry_kernel(cp, st, tel, k):
    """Row ``k`` of the controller's telemetry, in its ``telemetry_names`` order."""
    mode, abc = int(cp[CP_MODE]), int(cp[CP_ABC])
    if mode == SNAC_MODE:  # the costate; the LQR logs nothing
        tel[k, 0], tel[k, 1], tel[k, 2], tel[k, 3] = st[ST_LAM0], st[ST_LAM1], st[ST_LAM2], st[ST_LAM3]
        return
    if mode == LQR_MODE:
        return
    tel[k, 0], tel[k, 1], tel[k, 2] = st[ST_KU], st[ST_KQ], st[ST_KTH]
    j = 3
    if mode != 0:
        tel[k, 3], tel[k, 4], tel[k, 5] = st[ST_REJ], st[ST_XM0], st[ST_XM3]
        j = 6
    if abc == 1 or abc == 3:
        tel[k, j], tel[k, j + 1], tel[k, j + 2], tel[k, j + 3] = st[ST_W_U], st[ST_W_Q], st[ST_E_U], st[ST_E_Q]
    elif abc == 2:
        tel[k, j], tel[k, j + 1] = st[ST_W_U], st[ST_W_Q]
