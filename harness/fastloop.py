"""The analytic closed loop in one compiled loop: the fast path of :func:`harness.simulate.simulate`.

:func:`fly_kernel` flies the analytic plant (:func:`aircraft_models.analytic.step_kernel`) with NDI
or SNAC-NDI, optionally with either bias corrector, calling the same equation kernels the classes
call, in the order :func:`harness.simulate.simulate` calls them. What is not state of the loop is
prepared in Python from the existing objects (after their ``reset``): the references of every
step, SNAC-NDI's commanded equilibria, and the failure schedule flown on a shadow plant, as
per-step indices into small tables (plant constants and fault state; the controllers' model).

:func:`plan` says whether a run can take this path (the analytic plant, NDI/SNAC-NDI of this
package, no sensors and no atmosphere in the layer); anything else flies the Python loop.
:func:`fly_batch` steps many planned runs together, ``prange`` over the cores; each row is the
same computation as the run flown alone.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from aircraft_models.actuators import rate_limit_kernel
from aircraft_models.analytic import AnalyticPlant, step_kernel, substeps
from aircraft_models.failures import FailureSchedule
from aircraft_models.jit import kernel, parallel_kernel, prange
from aircraft_models.longitudinal import derivatives_kernel
from aircraft_models.plant import violation_kernel
from aircraft_models.states import LongitudinalState
from controllers.base import Reference
from controllers.bias_corrector import (
    AchievedControlsCorrector,
    DesiredAccelerationCorrector,
    achieved_update_kernel,
    apply_bias_kernel,
    desired_update_kernel,
    engine_model_kernel,
)
from controllers.ndi import (
    NDIController,
    NDIInversion,
    invert_approximate_kernel,
    invert_exact_kernel,
    normalised_state_kernel,
    pseudo_controls_kernel,
)
from controllers.snac_ndi import (
    SNACNDIController,
    advance_model_kernel,
    select_gains_kernel,
    snac_rates_kernel,
)

from .simulate import ReferenceSchedule

# indices into the scalar vector ``cp`` of fly_kernel
(_WN2, _TZW, _INV_TAU, _DE_MIN, _DE_MAX, _T_MIN, _T_MAX, _RATE, _DT, _NSUB, _EQ23, _EXACT, _KU, _KQ, _KTH,
 _MODE, _R1, _R2, _LIM, _CLIP, _F_KU, _F_KQ, _F_KTH, _ABC, _ETA_U, _ETA_Q, _SIGMA, _WMAX_U, _WMAX_Q,
 _TRIM_DE, _TRIM_T, _US0, _US1, _Y2DOT_TRIM, _Q_OVER_TH, _N_CP) = range(36)
#: SNAC-NDI reference model readings (0: plain NDI, constant gains)
MODES = {"commanded": 1, "offset": 2, "sensed": 3}
STATUS = ("ok", "diverged", "diverged")  # 1: the envelope, 2: a non-finite command


@dataclass
class Plan:
    """One run prepared for :func:`fly_kernel`: its arrays and what turns the output into a RunResult."""

    args: tuple
    n: int
    n_tel: int
    telemetry_names: tuple[str, ...]


def plan(plant, controller, model, trim, initial, reference, duration_s: float, dt_s: float,
         layer=None) -> Plan | None:
    """The run as fly_kernel's arguments, or None when this path cannot fly it exactly."""
    if type(plant) is not AnalyticPlant or type(controller) not in (NDIController, SNACNDIController):
        return None
    ad = controller.adaptation
    if ad is not None and type(ad) not in (AchievedControlsCorrector, DesiredAccelerationCorrector):
        return None
    if layer and (layer.sensor_specs or layer.atmosphere is not None):
        return None
    n = int(round(duration_s / dt_s))
    t = np.arange(n + 1) * dt_s
    obs = plant.reset(trim, initial)
    controller.reset(model, obs)
    inv: NDIInversion = controller._inv
    act, dyn = plant.act, plant.dyn
    # the failure schedule on a shadow plant: plant constants and fault state per step, the controllers' model
    p_rows, f_rows, pidx = [dyn.p.copy()], [(0.0, 0.0, act.rate, 0.0, 0.0)], np.zeros(n + 1, np.int64)
    c_rows, a_rows, midx = [inv.model.c], [inv.approx], np.zeros(n + 1, np.int64)
    if layer and layer.failures:
        shadow = AnalyticPlant(plant.aircraft, plant.envelope)
        shadow.reset(trim, initial)
        schedule = FailureSchedule(layer.failures, layer.aircraft)
        onsets = [f.after_s for f in schedule.failures]
        k = 0
        while k <= n:
            if not schedule._timed:  # nothing changes before the next onset: skip to it
                nxt = schedule._n_due
                k2 = n + 1 if nxt >= len(onsets) else max(k, int(np.searchsorted(t + 1e-9, onsets[nxt])))
                pidx[k:k2], midx[k:k2] = len(p_rows) - 1, len(c_rows) - 1
                k = k2
                if k > n:
                    break
            faults, aircraft = schedule.update(float(t[k]))
            if aircraft is not None:
                m = layer.model_for(aircraft)
                c_rows.append(m.c)
                a_rows.append(NDIInversion(m, inv.inverse, inv.pitch_rate_feedback).approx)
            if faults is not None:
                was = shadow.faults.elevator_stuck
                shadow.set_faults(faults)
                stick = 0.0 if was or not faults.elevator_stuck else (
                    1.0 if faults.elevator_stuck_rad is None else 2.0)
                p_rows.append(shadow.dyn.p.copy())
                f_rows.append((float(faults.elevator_stuck), float(faults.elevator_offset_rad),
                               min(act.rate, faults.elevator_rate_limit_rad_s), stick,
                               float(faults.elevator_stuck_rad or 0.0)))
            pidx[k], midx[k] = len(p_rows) - 1, len(c_rows) - 1
            k += 1
    refs = _references(reference, t)
    snac = type(controller) is SNACNDIController
    mode = MODES[controller.reference_model] if snac else 0
    eq = np.zeros((n + 1, 4))
    if mode in (1, 3):
        cache: dict = {}
        for k in [0, *np.flatnonzero(np.any(refs[1:] != refs[:-1], axis=1)) + 1, n + 1][:-1]:
            r = Reference(*refs[k].tolist())
            if r not in cache:
                cache[r] = controller._commanded_equilibrium(r)
            eq[k:] = cache[r]
    cp = np.zeros(_N_CP)
    g = controller.gains
    cp[[_WN2, _TZW, _INV_TAU, _DE_MIN, _DE_MAX, _T_MIN, _T_MAX, _RATE, _DT, _NSUB]] = (
        act.wn2, act.two_zeta_wn, act.inv_tau, act.de_min, act.de_max, act.T_min, act.T_max, act.rate, dt_s,
        substeps(dt_s, act.wn))
    cp[[_EQ23, _EXACT, _KU, _KQ, _KTH, _MODE]] = (inv.pitch_rate_feedback == "eq23", inv.inverse == "exact",
                                                  g.ku, g.kq, g.ktheta, mode)
    cp[[_TRIM_DE, _TRIM_T, _US0, _US1, _Y2DOT_TRIM, _Q_OVER_TH]] = (
        inv.trim_controls.elevator, inv.trim_controls.thrust, inv.us[0], inv.us[1], inv.y2dot_trim, inv.q_over_th)
    if snac:
        f = controller.floor
        cp[[_R1, _R2, _LIM, _CLIP, _F_KU, _F_KQ, _F_KTH]] = (controller.r1, controller.r2, controller.max_change,
                                                            controller.rule == "clip", f.ku, f.kq, f.ktheta)
        critic = controller.critic
        snac_c, flat, shapes, rc = np.array(controller._snac_model.c), critic.flat, critic.shapes, np.array(critic.rc)
    else:
        snac_c, flat, shapes, rc = np.zeros(32), np.zeros(1), np.zeros((0, 2), np.int64), np.ones(2)
    abc = 0 if ad is None else 1 if type(ad) is AchievedControlsCorrector else 2
    if ad is not None:
        cp[[_ABC, _ETA_U, _ETA_Q, _SIGMA]] = abc, ad.eta_u, ad.eta_q, ad.sigma
        if abc == 1:
            cp[[_WMAX_U, _WMAX_Q]] = ad.w_max
    n_tel = len(controller.telemetry_names)
    x0 = plant._x.copy()
    args = (cp, x0, np.array(plant.envelope.limits), np.array(p_rows), np.array(f_rows), pidx,
            np.array(c_rows), np.array(a_rows), midx, np.array(inv.trim4), np.array(inv.xs), refs, eq,
            snac_c, flat, shapes, rc, n, n_tel)
    return Plan(args, n, n_tel, tuple(controller.telemetry_names))


def _references(reference, t: np.ndarray) -> np.ndarray:
    """(U, theta) of every step; a ReferenceSchedule summed as its __call__ sums (same order)."""
    if type(reference) is not ReferenceSchedule:
        return np.array([tuple(reference(float(tk))) for tk in t], dtype=float)
    refs = np.empty((len(t), 2))
    refs[:] = tuple(reference.base)
    for s in reference.steps:
        refs[s.time_s <= t + 1e-9, 0 if s.channel == "U" else 1] += s.size
    return refs


@kernel
def fly_kernel(cp, x0, limits, P, FT, pidx, C, A, midx, trim4, xs, refs, eq, snac_c, flat, shapes, rc, n, n_tel):
    """One closed loop of :func:`harness.simulate.simulate` on the analytic plant, compiled.

    Returns the log (12, n+1) in :data:`harness.simulate.CHANNELS` order, the controller
    telemetry (n_tel, n+1) (a channel per row: contiguous, as the scoring and metrics read them),
    the status (0 ok, 1 envelope left, 2 non-finite command) and the last logged step."""
    log = np.full((12, n + 1), np.nan)
    tel = np.full((n_tel, n + 1), np.nan)
    dt, nsub, mode, abc = cp[_DT], int(cp[_NSUB]), int(cp[_MODE]), int(cp[_ABC])
    eq23, exact = cp[_EQ23] != 0.0, cp[_EXACT] != 0.0
    x = x0.copy()
    de_lim = x0[4]
    pi = 0  # healthy until the schedule's first entry acts
    stuck, offset, rate = FT[0, 0] != 0.0, FT[0, 1], FT[0, 2]
    d = derivatives_kernel(P[pi], x[0], x[1], x[2], x[3], x[4] + offset, x[6])
    U, W, Q, th, Udot, Qdot, de_a, T_a = x[0], x[1], x[2], x[3], d[0], d[2], x[4] + offset, x[6] * P[pi, 22]
    ku, kq, kth = cp[_KU], cp[_KQ], cp[_KTH]
    rejections = 0.0
    xm = np.zeros(4)
    ref_U, ref_th = np.nan, np.nan
    u1p, u2p = 0.0, 0.0
    cmd_de, cmd_T = cp[_TRIM_DE], cp[_TRIM_T]
    have_cmd = False
    w_u, w_q, e_u, e_q = 0.0, 0.0, 0.0, 0.0
    thrust_m = np.nan
    last_u, last_q, have_last = 0.0, 0.0, False
    status, k_end = 0, n
    for k in range(n + 1):
        if pidx[k] != pi:  # a failure acts from this step on the plant
            pi = pidx[k]
            if FT[pi, 3] != 0.0:
                if FT[pi, 3] == 2.0:
                    x[4] = FT[pi, 4]
                x[5] = 0.0
            stuck, offset, rate = FT[pi, 0] != 0.0, FT[pi, 1], FT[pi, 2]
        mi = midx[k]
        c = C[mi]
        cc = (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12], c[13], c[14],
              c[15], c[16], c[17], c[18], c[19], c[20], c[21], c[22], c[23], c[24], c[25], c[26], c[27], c[28],
              c[29], c[30], c[31])
        rU, rth = refs[k, 0], refs[k, 1]
        # NDI: normalise (Eq. 5), gains, pseudo-controls (Eqs. 20, 23/34)
        x1, x2, x3, x4 = normalised_state_kernel(trim4, xs, U, W, Q, th)
        e1 = x1 - (rU - trim4[0]) / xs[0]
        e2 = x4 - (rth - trim4[3]) / xs[3]
        if mode != 0:
            new_command = not (rU == ref_U and rth == ref_th)
            first = k == 0
            ref_U, ref_th = rU, rth
            if mode == 3:
                xm[0], xm[1], xm[2], xm[3] = x1 - eq[k, 0], x2 - eq[k, 1], x3 - eq[k, 2], x4 - eq[k, 3]
            elif new_command and mode == 2:
                xm[0], xm[1], xm[2], xm[3] = e1, x2, x3, e2
            elif new_command:
                if first and abs(e1 - x1) < 1e-12 and abs(e2 - x4) < 1e-12:
                    xm[0], xm[1], xm[2], xm[3] = x1, x2, x3, x4
                else:
                    xm[0], xm[1], xm[2], xm[3] = eq[k, 0], eq[k, 1], eq[k, 2], eq[k, 3]
            sc = (snac_c[0], snac_c[1], snac_c[2], snac_c[3], snac_c[4], snac_c[5], snac_c[6], snac_c[7],
                  snac_c[8], snac_c[9], snac_c[10], snac_c[11], snac_c[12], snac_c[13], snac_c[14], snac_c[15],
                  snac_c[16], snac_c[17], snac_c[18], snac_c[19], snac_c[20], snac_c[21], snac_c[22], snac_c[23],
                  snac_c[24], snac_c[25], snac_c[26], snac_c[27], snac_c[28], snac_c[29], snac_c[30], snac_c[31])
            rct = (rc[0], rc[1])
            xd = snac_rates_kernel(sc, flat, shapes, rct, xm[0], xm[1], xm[2], xm[3])
            q_over_th = cp[_Q_OVER_TH]
            s = xm[2] * q_over_th if eq23 else xm[2]
            ku, kq, kth, rej = select_gains_kernel(ku, kq, kth, xm[0], xd[0], s, xm[3], xd[2] * q_over_th,
                                                   cp[_R1], cp[_R2], cp[_LIM], cp[_CLIP] != 0.0,
                                                   cp[_F_KU], cp[_F_KQ], cp[_F_KTH])
            rejections += rej
            if mode != 3:
                a1, a2, a3, a4 = advance_model_kernel(sc, flat, shapes, rct, xm[0], xm[1], xm[2], xm[3],
                                                      xd[0], xd[1], xd[2], xd[3], dt)
                xm[0], xm[1], xm[2], xm[3] = a1, a2, a3, a4
        nu1, nu3 = pseudo_controls_kernel(ku, kq, kth, x3, e1, e2, cp[_Y2DOT_TRIM], cp[_Q_OVER_TH], eq23)
        # the bias corrector (Eqs. 38-39)
        if abc == 1:
            if math.isnan(thrust_m) or not have_cmd:
                thrust_m = T_a
            else:
                thrust_m = engine_model_kernel(thrust_m, min(max(cmd_T, cp[_T_MIN]), cp[_T_MAX]), dt, cp[_INV_TAU])
            if math.isfinite(Udot) and have_cmd:
                w_u, w_q, e_u, e_q = achieved_update_kernel(
                    cc, (trim4[0], trim4[1], trim4[2], trim4[3]), (xs[0], xs[1], xs[2], xs[3]),
                    (cp[_TRIM_DE], cp[_TRIM_T]), (cp[_US0], cp[_US1]), w_u, w_q, x1, x2, x3, x4, de_a, thrust_m,
                    Udot, Qdot, cp[_SIGMA], cp[_ETA_U], cp[_ETA_Q], cp[_WMAX_U], cp[_WMAX_Q])
            nu1, nu3 = apply_bias_kernel(nu1, nu3, xs[0], xs[2], w_u, w_q)
        elif abc == 2:
            if have_last and math.isfinite(Udot):
                w_u, w_q = desired_update_kernel(w_u, w_q, last_u, last_q, Udot, Qdot, cp[_SIGMA], cp[_ETA_U],
                                                 cp[_ETA_Q])
            last_u, last_q, have_last = nu1 * xs[0], math.degrees(nu3 * xs[2]), True
            nu1, nu3 = apply_bias_kernel(nu1, nu3, xs[0], xs[2], w_u, w_q)
        # inversion (Eqs. 22, 25 or 33) and the physical command
        if exact:
            u1p, u2p = invert_exact_kernel(cc, x1, x2, x3, x4, nu1, nu3, u1p)
        else:
            a = A[mi]
            ak = (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13], a[14],
                  a[15], a[16], a[17], a[18], a[19], a[20], a[21])
            u1p, u2p = invert_approximate_kernel(ak, U, W, Q, th, nu1 * xs[0], nu3 * xs[2])
        cmd_de, cmd_T = cp[_TRIM_DE] + u1p * cp[_US0], cp[_TRIM_T] + u2p * cp[_US1]
        have_cmd = True
        _record(log, k, U, W, Q, th, de_a, T_a, cmd_de, cmd_T, rU, rth, Udot, Qdot)
        j = 3
        tel[0, k], tel[1, k], tel[2, k] = ku, kq, kth
        if mode != 0:
            tel[3, k], tel[4, k], tel[5, k] = rejections, xm[0], xm[3]
            j = 6
        if abc == 1:
            tel[j, k], tel[j + 1, k], tel[j + 2, k], tel[j + 3, k] = w_u, w_q, e_u, e_q
        elif abc == 2:
            tel[j, k], tel[j + 1, k] = w_u, w_q
        if k == n:
            break
        if not (math.isfinite(cmd_de) and math.isfinite(cmd_T)):
            status, k_end = 2, k
            break
        # the plant step: rate limiter, clipped thrust, RK4 with servo sub-steps (Eqs. 1-2, 40-41)
        de_lim = rate_limit_kernel(de_lim, cmd_de, rate * dt)
        x = step_kernel(P[pi], x, de_lim, min(max(cmd_T, cp[_T_MIN]), cp[_T_MAX]), dt, nsub, cp[_WN2], cp[_TZW],
                        cp[_INV_TAU], cp[_DE_MIN], cp[_DE_MAX], stuck, offset)
        U, W, Q, th = x[0], x[1], x[2], x[3]
        de_a, T_a = x[4] + offset, x[6] * P[pi, 22]
        if violation_kernel((limits[0], limits[1], limits[2], limits[3], limits[4]), U, W, Q, th) != 0:
            status, k_end = 1, k + 1
            _record(log, k + 1, U, W, Q, th, de_a, T_a, cmd_de, cmd_T, rU, rth, np.nan, np.nan)
            break
        d = derivatives_kernel(P[pi], U, W, Q, th, de_a, x[6])
        Udot, Qdot = d[0], d[2]
    return log, tel, status, k_end


@kernel
def _record(log, k, U, W, Q, th, de, T, cmd_de, cmd_T, rU, rth, Udot, Qdot):
    """One row of :data:`harness.simulate.CHANNELS` (display units)."""
    log[0, k], log[1, k], log[2, k], log[3, k] = U, W, math.degrees(Q), math.degrees(th)
    log[4, k], log[5, k], log[6, k], log[7, k] = math.degrees(de), T, math.degrees(cmd_de), cmd_T
    log[8, k], log[9, k], log[10, k], log[11, k] = rU, math.degrees(rth), Udot, math.degrees(Qdot)


def result(p: Plan, out, controller_name: str, plant, dt_s: float):
    """The RunResult of a flown plan, as :func:`harness.simulate.simulate` builds it."""
    from .simulate import CHANNELS, RunResult

    log, tel, status, k_end = out
    n = p.n
    t = np.arange(n + 1) * dt_s
    reason = ""
    if status == 1:
        s = LongitudinalState(*(float(v) for v in log[:4, k_end]))
        s = LongitudinalState(s.U, s.W, math.radians(s.Q), math.radians(s.theta))
        reason = f"t = {t[k_end]:.2f} s: {plant.envelope.violation(s)}"
    elif status == 2:
        reason = f"controller gave a non-finite command at t = {t[k_end]:.2f} s"
    m = k_end + 1
    return RunResult(controller_name, plant.name, t[:m], {c: log[i, :m] for i, c in enumerate(CHANNELS)},
                     {c: tel[i, :m] for i, c in enumerate(p.telemetry_names)}, STATUS[status], reason,
                     float(t[max(k_end, 0)]))


def fly(p: Plan):
    """Fly one plan: (log, tel, status, k_end)."""
    return fly_kernel(*p.args)


@parallel_kernel
def _batch_kernel(cps, x0s, limits, P, FT, pidx, C, A, midx, trim4, xs, refs, eq, snac_c, flat, shapes, rc, n,
                  n_tel, logs, tels, status, k_end):
    for i in prange(cps.shape[0]):
        log, tel, st, ke = fly_kernel(cps[i], x0s[i], limits[i], P[i], FT[i], pidx[i], C[i], A[i], midx[i],
                                      trim4[i], xs[i], refs[i], eq[i], snac_c[i], flat[i], shapes[i], rc[i], n,
                                      n_tel)
        logs[i], tels[i], status[i], k_end[i] = log, tel, st, ke


def fly_batch(plans: list[Plan]):
    """Fly plans of equal length and telemetry together (``prange`` over the cores): a list of
    (log, tel, status, k_end), each the same computation as :func:`fly` of that plan."""
    n, n_tel = plans[0].n, plans[0].n_tel
    if any(p.n != n or p.n_tel != n_tel for p in plans):
        raise ValueError("a batch needs plans of one length and one telemetry")

    def stack(i):
        arrays = [p.args[i] for p in plans]
        shape = tuple(max(a.shape[d] for a in arrays) for d in range(arrays[0].ndim))
        out = np.zeros((len(arrays), *shape), arrays[0].dtype)
        for j, a in enumerate(arrays):  # tables of unequal length: padded, never indexed past their rows
            out[(j, *(slice(0, s) for s in a.shape))] = a
        return out

    if any(p.args[15].shape != plans[0].args[15].shape for p in plans):
        raise ValueError("a batch needs critics of one shape")
    cols = [stack(i) for i in range(17)]
    b = len(plans)
    logs, tels = np.empty((b, 12, n + 1)), np.empty((b, n_tel, n + 1))
    status, k_end = np.empty(b, np.int64), np.empty(b, np.int64)
    _batch_kernel(*cols, n, n_tel, logs, tels, status, k_end)
    return [(logs[i], tels[i], int(status[i]), int(k_end[i])) for i in range(b)]


class BatchCollector:
    """Steps the fast-path runs of several threads together: each thread flies its samples through
    the ordinary :func:`harness.run.run_scenario`; its :func:`harness.simulate.simulate` hands the
    plan here (:func:`fly`) and waits; once every live thread is waiting (or done), the waiting plans
    fly as one :func:`fly_batch` and every thread goes on with its own row."""

    def __init__(self, threads: int) -> None:
        self._cv = threading.Condition()
        self._active = threads
        self._pending: list[list] = []
        self.batches: list[int] = []  # sizes of the batches flown, for the benchmark and tests

    def submit(self, p: Plan):
        with self._cv:
            slot = [p, None, None]
            self._pending.append(slot)
            self._maybe_fly()
            while slot[1] is None and slot[2] is None:
                self._cv.wait()
        err = slot[2]
        if isinstance(err, BaseException):
            raise err
        return slot[1]

    def leave(self) -> None:
        """A thread has finished its samples."""
        with self._cv:
            self._active -= 1
            self._maybe_fly()

    def _maybe_fly(self) -> None:
        if not self._pending or len(self._pending) < self._active:
            return
        pending, self._pending = self._pending, []
        groups: dict[tuple, list[list]] = {}
        for slot in pending:
            p = slot[0]
            groups.setdefault((p.n, p.n_tel, p.args[15].shape), []).append(slot)
        for slots in groups.values():
            try:
                outs = fly_batch([s[0] for s in slots]) if len(slots) > 1 else [fly(slots[0][0])]
                for s, o in zip(slots, outs):
                    s[1] = o
            except Exception as exc:  # every waiting thread sees it, none hangs
                for s in slots:
                    s[2] = exc
            self.batches.append(len(slots))
        self._cv.notify_all()


_COLLECTOR: BatchCollector | None = None


def fly_or_submit(p: Plan):
    """:func:`fly`, or through the active :class:`BatchCollector` (see :func:`batched`)."""
    c = _COLLECTOR
    return c.submit(p) if c is not None else fly(p)


def batched(jobs: list, work) -> list:
    """Run ``work(job)`` for every job in its own thread, their fast-path runs stepping together;
    returns the results in order."""
    global _COLLECTOR
    if len(jobs) < 2:
        return [work(j) for j in jobs]
    collector = BatchCollector(len(jobs))
    results: list = [None] * len(jobs)

    def run(i: int) -> None:
        try:
            results[i] = work(jobs[i])
        finally:
            collector.leave()

    _COLLECTOR = collector
    try:
        threads = [threading.Thread(target=run, args=(i,)) for i in range(len(jobs))]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    finally:
        _COLLECTOR = None
    return results
