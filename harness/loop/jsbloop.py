"""The JSBSim closed loop at the FDM's own rate: the fast path of :func:`harness.loop.simulate.simulate` on JSBSim.

JSBSim steps in C++ and cannot be called from compiled code, so the loop stays in Python, but
each control step does only what it must there: read the properties the step needs through cached
property nodes into one array, make one compiled call (:func:`step_kernel_jsbsim`), write the four
commands, and run the FDM's sub-steps (the commands held between them). The compiled call holds
everything else, in the order :func:`harness.loop.simulate.simulate` and
:meth:`~aircraft_models.jsbsim.plant.JSBSimPlant.step` do it: the envelope check, the log row,
the controller (:func:`controllers.compiled.step_kernel`), its telemetry and the plant's, and the
plant's side of the command (the elevator faults, the pitch chain, the thrust-map inversion at the
current U, the lateral hold), each an equation kernel the Python path calls too.

:func:`plan` takes a run after the loop's reset (plant, layer, controller reset, the failures due at
the start applied): NDI/SNAC-NDI of this package (with either corrector) on
:class:`~aircraft_models.jsbsim.plant.JSBSimPlant`, failures allowed (applied when they fall due,
through the run's :class:`~harness.loop.layer.Layer`), sensors and atmosphere (the FDM's own: gusts and
turbulence started by the plant's method at the start of each step, as its step does). :func:`fly`
flies it and builds the :class:`~harness.loop.simulate.RunResult` that loop builds.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aircraft_models.jit import kernel
from aircraft_models.jsbsim.elevator import faulty_elevator_kernel, norm_kernel
from aircraft_models.jsbsim.lateral import hold_kernel
from aircraft_models.jsbsim.thrust import throttle_kernel
from aircraft_models.plant import PlantError, violation_kernel
from aircraft_models.states import LongitudinalState
from controllers import compiled
from controllers.compiled import N_CP, N_ST, step_kernel, telemetry_kernel
from harness.loop.fastloop import _record, _references, _sensors
from harness.loop.sensors import sensor_chain_kernel

# the loop's float array ``st``: the controller's state (controllers.compiled.ST_*) first, then the plant's
# (the last elevator command before faults, the bank integral, the last lateral and throttle commands),
# the thrust scale the plant's observation applies to the thrust read (the faults of the FDM step that
# produced it), the properties read after each FDM step, and the four commands to write
(S_DE_PREV, S_INTEGRAL, S_AIL, S_RUD, S_THROTTLE, S_OBS_SCALE,
 R_U, R_W, R_Q, R_TH, R_UDOT, R_QDOT, R_DE, R_T, R_PHI, R_P, R_BETA, R_R, R_ALT, R_UA, R_WA,
 O_ELEV, O_THROTTLE, O_AIL, O_RUD, N_S) = range(N_ST, N_ST + 26)
#: the property read into each R_* slot, by PROPERTIES role, in slot order (the aero velocities give the
#: wind, JSBSimPlant.wind_body)
READS = ("U", "W", "Q", "theta", "Udot", "Qdot", "elevator_pos", "thrust", "phi", "P", "beta", "R", "altitude",
         "U_aero", "W_aero")
# the plant's constants, after the controller's (controllers.compiled.CP_*) in ``params``
(P_PITCH_TRIM, P_RAD_MIN, P_RAD_MAX, P_THROTTLE_BIAS, P_MAP_T0, P_MAP_DT, P_MAP_U0, P_MAP_DU,
 P_AIL0, P_RUD0, P_PHI0, P_BETA0, P_K_PHI, P_K_I, P_K_P, P_K_BETA, P_K_R,
 P_THRUST_SCALE, P_STUCK, P_STUCK_AT, P_RATE_LIMIT, P_OFFSET, P_DT,
 P_V_MIN, P_V_MAX, P_ALPHA_MAX, P_THETA_MAX, P_Q_MAX, P_N, P_N_TEL, P_MAP_NK, P_MAP_NJ, P_ATM, N_P) = range(
    N_CP, N_CP + 34)
#: the plant's telemetry channels (JSBSimPlant.telemetry), in its order
PLANT_TELEMETRY = ("phi_deg", "beta_deg", "aileron_cmd", "rudder_cmd", "throttle", "altitude_ft")
# step_kernel's answers
GO, END, DIVERGED, NON_FINITE = 0, 1, 2, 3
# then, in ``params`` from N_P on: the controllers' model (54: Eq. 6's constants, the approximate inverse's),
# trim (4), scales (4), the SNAC reference model (32), the critic's Rc (2), then the inverted thrust map's grid
_M, _TRIM4, _XS, _SNAC_C, _RC, _MAP = (N_P + i for i in (0, 54, 58, 62, 94, 96))
# ``rec``'s columns: the log (simulate.CHANNELS, 12), the controller's telemetry, the plant's, the
# schedule the kernel reads (the reference (U, theta) and SNAC-NDI's commanded equilibrium (4)), then
# the layer's channels (the sensed signals, the wind: JSBPlan.layer_channels)


@kernel
def step_kernel_jsbsim(k, st, params, flat, shapes, rec, chans, specs, noise, hist):
    """Control step ``k`` on the properties just read into ``st``: GO with the commands in ``st``'s
    O_* slots, END after the last row, DIVERGED (the state read has left the envelope; its row logged
    with the last command and reference) or NON_FINITE (the controller's command). The controller
    sees the state through the layer (Layer.sense: air data in wind, then the sensors' tables of
    :func:`harness.loop.fastloop._sensors`, ``hist`` their true values). Few arguments: each costs the call
    from Python about 0.1 us."""
    cp, cst = params[:N_CP], st[:N_ST]
    n, n_tel = int(params[P_N]), int(params[P_N_TEL])
    js = 18 + n_tel  # the schedule's columns in rec
    U, W, Q, th = st[R_U], st[R_W], st[R_Q], st[R_TH]
    Udot, Qdot, de_a, T_a = st[R_UDOT], st[R_QDOT], st[R_DE], st[R_T] * st[S_OBS_SCALE]
    if k > 0 and violation_kernel((params[P_V_MIN], params[P_V_MAX], params[P_ALPHA_MAX], params[P_THETA_MAX],
                                   params[P_Q_MAX]), U, W, Q, th) != 0:
        _record(rec.T, k, U, W, Q, th, de_a, T_a, cst[compiled.ST_CMD_DE], cst[compiled.ST_CMD_T],
                rec[k - 1, js], rec[k - 1, js + 1], Udot, Qdot)
        return DIVERGED
    rU, rth = rec[k, js], rec[k, js + 1]
    dt = params[P_DT]
    # what the controller sees (Layer.sense): U, W air-relative in wind, then the sensors
    sU, sW, sQ, sth, sUd, sQd = U, W, Q, th, Udot, Qdot
    jl = js + 6  # the layer's columns
    n_ch = chans.shape[0]
    if params[P_ATM] != 0.0:
        wu, ww = U - st[R_UA], W - st[R_WA]
        if not (wu == 0.0 and ww == 0.0):
            sU, sW = U - wu, W - ww
        rec[k, jl + n_ch], rec[k, jl + n_ch + 1] = wu, ww
    if n_ch:
        vals = np.array((sU, sW, sQ, sth, sUd, sQd))
        for c in range(n_ch):
            i, scale, ns = int(chans[c, 0]), chans[c, 1], int(chans[c, 2])
            hist[c, k] = vals[i] * scale
            v = sensor_chain_kernel(k * dt, hist[c], k + 1, specs[c, :ns], noise[c, :ns, k])
            rec[k, jl + c] = v
            vals[i] = v / scale
        sU, sW, sQ, sth, sUd, sQd = vals[0], vals[1], vals[2], vals[3], vals[4], vals[5]
    cmd_de, cmd_T = step_kernel(cp, cst, params[_M:_TRIM4], params[_TRIM4:_XS], params[_XS:_SNAC_C],
                                params[_SNAC_C:_RC], flat, shapes, params[_RC:_MAP], rec[k, js + 2:js + 6],
                                sU, sW, sQ, sth, sUd, sQd, de_a, T_a, rU, rth, k == 0, dt)
    _record(rec.T, k, U, W, Q, th, de_a, T_a, cmd_de, cmd_T, rU, rth, Udot, Qdot)  # rec: a row a step
    telemetry_kernel(cp, cst, rec[:, 12:12 + n_tel], k)
    j = 12 + n_tel
    rec[k, j], rec[k, j + 1] = math.degrees(st[R_PHI]), math.degrees(st[R_BETA])
    rec[k, j + 2], rec[k, j + 3], rec[k, j + 4], rec[k, j + 5] = st[S_AIL], st[S_RUD], st[S_THROTTLE], st[R_ALT]
    if k == n:
        return END
    if not (math.isfinite(cmd_de) and math.isfinite(cmd_T)):
        return NON_FINITE
    # the plant's side (JSBSimPlant.step): elevator faults, pitch chain, thrust map at the current U, lateral hold
    surface, st[S_DE_PREV] = faulty_elevator_kernel(cmd_de, st[S_DE_PREV], params[P_STUCK] != 0.0,
                                                    params[P_STUCK_AT], params[P_RATE_LIMIT], params[P_OFFSET], dt)
    st[O_ELEV] = norm_kernel(params[P_RAD_MIN], params[P_RAD_MAX], surface) - params[P_PITCH_TRIM]
    rows = params[_MAP:_MAP + int(params[P_MAP_NK]) * int(params[P_MAP_NJ])].reshape(
        (int(params[P_MAP_NK]), int(params[P_MAP_NJ])))
    thr = throttle_kernel(rows, params[P_MAP_T0], params[P_MAP_DT], params[P_MAP_U0], params[P_MAP_DU], cmd_T,
                          U) + params[P_THROTTLE_BIAS]
    st[S_THROTTLE] = st[O_THROTTLE] = 0.0 if thr < 0.0 else 1.0 if thr > 1.0 else thr
    ail, rud, st[S_INTEGRAL] = hold_kernel(params[P_AIL0], params[P_RUD0], params[P_PHI0], params[P_BETA0],
                                           params[P_K_PHI], params[P_K_I], params[P_K_P], params[P_K_BETA],
                                           params[P_K_R], st[S_INTEGRAL], st[R_PHI], st[R_P], st[R_BETA], st[R_R],
                                           dt)
    st[S_AIL] = st[O_AIL] = ail
    st[S_RUD] = st[O_RUD] = rud
    st[S_OBS_SCALE] = params[P_THRUST_SCALE]  # the faults the next observation is made under
    return GO


@dataclass
class JSBPlan:
    """A reset JSBSim run as :func:`step_kernel_jsbsim`'s arrays."""

    n: int
    dt_s: float
    st: np.ndarray
    params: np.ndarray
    controller: compiled.CompiledController
    rec: np.ndarray
    sensors: tuple  # harness.loop.fastloop._sensors's tables (channels, entries, draws) and a history per channel
    layer_channels: tuple[str, ...]


class _ModelSink:
    """What :meth:`harness.loop.layer.Layer.update` calls on a model-error failure: the compiled controller's model."""

    def __init__(self, p: JSBPlan) -> None:
        self._p = p

    def set_model(self, model) -> None:
        self._p.controller.set_model(model)
        self._p.params[_M:_TRIM4] = self._p.controller.model


def plan(plant, controller, reference, duration_s: float, dt_s: float, layer=None) -> JSBPlan | None:
    """The reset run as arrays, or None when this path cannot fly it exactly (see the module docstring)."""
    from aircraft_models.jsbsim.plant import JSBSimPlant

    if type(plant) is not JSBSimPlant or plant._fdm is None:
        return None
    cc = compiled.prepare(controller)
    if cc is None:
        return None
    n = int(round(duration_s / dt_s))
    t = np.arange(n + 1) * dt_s
    refs = _references(reference, t)
    n_tel = len(cc.telemetry_names)
    chans, specs, noise, names = _sensors(layer, dt_s, n)
    atm = layer is not None and layer.atmosphere is not None
    if atm:
        names += ("wind_u_fps", "wind_w_fps")
    rec = np.full((n + 1, 18 + n_tel + 6 + len(names)), np.nan)
    sched = rec[:, 18 + n_tel:24 + n_tel]
    sched[:, :2] = refs
    eq = compiled.commanded_equilibria(cc, refs)
    if eq is None:
        return None
    sched[:, 2:] = eq
    if dt_s != plant._dt:
        plant._set_substeps(dt_s)
    tmap, hold, chain, env = plant._map, plant._hold, plant.chain, plant.envelope
    params = np.zeros(_MAP + tmap.rows.size)
    params[:N_CP] = cc.cp
    params[P_PITCH_TRIM:P_MAP_DU + 1] = (plant._pitch_trim, chain.rad_min, chain.rad_max, plant._throttle_bias,
                                         tmap.T0, tmap.dT, tmap.U0, tmap.dU)
    params[P_AIL0:P_K_R + 1] = hold.gains()
    params[P_DT] = dt_s
    params[P_V_MIN:P_Q_MAX + 1] = env.limits
    params[[P_N, P_N_TEL, P_MAP_NK, P_MAP_NJ, P_ATM]] = n, n_tel, *tmap.rows.shape, atm
    params[_M:_MAP] = np.concatenate([cc.model, cc.trim4, cc.xs, cc.snac_c, cc.rc])
    params[_MAP:] = tmap.rows.ravel()
    st = np.zeros(N_S)
    st[:N_ST] = cc.state
    st[[S_DE_PREV, S_INTEGRAL, S_AIL, S_RUD, S_THROTTLE]] = (plant._de_prev, hold.integral, hold.aileron,
                                                            hold.rudder, plant._throttle)
    st[S_OBS_SCALE] = 1.0  # the reset's observation: every run starts healthy
    p = JSBPlan(n, dt_s, st, params, cc, rec, (chans, specs, noise, np.zeros((len(chans), n + 1))), names)
    _faults_into(p, plant)
    return p


def _faults_into(p: JSBPlan, plant) -> None:
    """The plant's fault state, as the kernel reads it."""
    f = plant.faults
    p.params[[P_THRUST_SCALE, P_STUCK, P_STUCK_AT, P_RATE_LIMIT, P_OFFSET]] = (
        f.thrust_scale, f.elevator_stuck, plant._stuck_at if f.elevator_stuck else 0.0, f.elevator_rate_limit_rad_s,
        f.elevator_offset_rad)


def fly(p: JSBPlan, plant, controller_name: str, layer=None, progress: Callable[[int], None] | None = None):
    """Fly a plan; the RunResult :func:`harness.loop.simulate.simulate`'s Python loop builds for the same run."""
    from harness.loop.simulate import CHANNELS, RunResult

    n, dt_s, st, params, rec = p.n, p.dt_s, p.st, p.params, p.rec
    cc = p.controller
    flat, shapes, n_tel = cc.flat, cc.shapes, len(cc.telemetry_names)
    t = np.arange(n + 1) * dt_s
    fdm = plant._fdm
    pm = fdm.get_property_manager()
    from aircraft_models.jsbsim.properties import PROPERTIES

    rU, rW, rQ, rth, rUdot, rQdot, rde, rT, rphi, rP, rbeta, rR, ralt, rUa, rWa = (
        pm.get_node(PROPERTIES[role]).get_double_value for role in READS)
    chans, specs, noise, hist = p.sensors
    atmosphere = plant._atmosphere_step if layer is not None and layer.atmosphere is not None else None
    t_plant = plant._t  # the plant's clock, accumulated as its step keeps it (the gusts' and turbulence's onsets)
    w_elev, w_throttle, w_ail, w_rud = plant._w_elev, plant._w_throttle, plant._w_ail, plant._w_rud
    run, substeps = fdm.run, plant._substeps
    schedule = layer._schedule if layer else None
    sink = _ModelSink(p)
    step = step_kernel_jsbsim
    # the slots as locals: the loop below is the per-step Python cost
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14 = range(R_U, R_WA + 1)
    o0, o1, o2, o3 = O_ELEV, O_THROTTLE, O_AIL, O_RUD
    status, reason, k_end = "ok", "", n
    stopped, error, k = False, "", 0
    k_due = _next_due(schedule, t, 1)
    st[a0], st[a1], st[a2], st[a3] = rU(), rW(), rQ(), rth()
    st[a4], st[a5], st[a6], st[a7] = rUdot(), rQdot(), rde(), rT()
    st[a8], st[a9], st[a10], st[a11], st[a12] = rphi(), rP(), rbeta(), rR(), ralt()
    st[a13], st[a14] = rUa(), rWa()
    try:
        for k in range(n + 1):
            if k == k_due:  # failures fall due (or a timed one changes): the layer applies them
                s = LongitudinalState(st[R_U], st[R_W], st[R_Q], st[R_TH])
                if not plant.envelope.violation(s):  # a run that has left the envelope ends first
                    try:
                        layer.update(t[k], plant, sink)
                    except PlantError as exc:
                        status, reason, k_end = "failed", f"plant failed at t = {t[k]:.2f} s: {exc}", k - 1
                        break
                    _faults_into(p, plant)
                k_due = _next_due(schedule, t, k + 1)
            code = step(k, st, params, flat, shapes, rec, chans, specs, noise, hist)
            if code:
                if code == DIVERGED:
                    s = LongitudinalState(st[R_U], st[R_W], st[R_Q], st[R_TH])
                    status, reason, k_end = "diverged", f"t = {t[k]:.2f} s: {plant.envelope.violation(s)}", k
                elif code == NON_FINITE:
                    status, reason, k_end = "diverged", f"controller gave a non-finite command at t = {t[k]:.2f} s", k
                break
            if atmosphere is not None:  # gusts and turbulence due at the start of this step (JSBSimPlant.step)
                plant._t = t_plant
                atmosphere()
                t_plant += dt_s
            w_elev(st[o0])
            w_throttle(st[o1])
            w_ail(st[o2])
            w_rud(st[o3])
            try:
                for _ in substeps:
                    if not run():  # False when JSBSim ends the simulation
                        stopped = True
                        break
            except Exception as exc:  # the binding raises jsbsim.BaseError and plain RuntimeErrors
                error = f"JSBSim raised at t = {fdm.get_sim_time():.3f} s: {type(exc).__name__}: {exc}"
            if stopped or error:
                error = error or f"JSBSim stopped the simulation at t = {fdm.get_sim_time():.3f} s"
                status, reason, k_end = "failed", f"plant failed at t = {t[k]:.2f} s: {error}", k
                break
            st[a0], st[a1], st[a2], st[a3] = rU(), rW(), rQ(), rth()
            st[a4], st[a5], st[a6], st[a7] = rUdot(), rQdot(), rde(), rT()
            st[a8], st[a9], st[a10], st[a11], st[a12] = rphi(), rP(), rbeta(), rR(), ralt()
            st[a13], st[a14] = rUa(), rWa()
            if progress and k % 500 == 499 and not plant.envelope.violation(
                    LongitudinalState(st[R_U], st[R_W], st[R_Q], st[R_TH])):  # as the Python loop: a step kept
                progress(500)
    finally:
        _sync_plant(p, plant, k)
    if progress:
        progress(n % 500 if status == "ok" else 0)
    m = k_end + 1
    channels = {c: rec[:m, i] for i, c in enumerate(CHANNELS)}
    channels.update({c: rec[:m, 24 + n_tel + i] for i, c in enumerate(p.layer_channels)})
    channels.update({f"plant_{c}": rec[:m, 12 + n_tel + i] for i, c in enumerate(PLANT_TELEMETRY)})
    return RunResult(controller_name, plant.name, t[:m], channels,
                     {c: rec[:m, 12 + i] for i, c in enumerate(cc.telemetry_names)}, status, reason,
                     float(t[max(k_end, 0)]))


def _next_due(schedule, t: np.ndarray, k: int) -> int:
    """The first step from ``k`` on at which the failure schedule has something to apply (past the end: none)."""
    if schedule is None:
        return len(t)
    if schedule._timed:
        return k
    i = schedule._n_due
    if i >= len(schedule.failures):
        return len(t)
    return max(k, int(np.searchsorted(t + 1e-9, schedule.failures[i].after_s)))


def _sync_plant(p: JSBPlan, plant, k: int) -> None:
    """The plant's own record of the commands it holds, as its step would have left it."""
    st = p.st
    plant._de_prev, plant._throttle = float(st[S_DE_PREV]), float(st[S_THROTTLE])
    plant._hold.integral, plant._hold.aileron, plant._hold.rudder = (float(st[S_INTEGRAL]), float(st[S_AIL]),
                                                                     float(st[S_RUD]))
    plant._t = k * p.dt_s
