"""The JSBSim closed loop at the FDM's own rate: the fast path of :func:`harness.loop.simulate.simulate` on JSBSim.

Each control step reads the properties the step needs through the plant's property nodes into one array,
makes one compiled call (:func:`step_kernel_jsbsim`), writes the four commands, and runs the FDM's sub-steps
(the commands held between them), all through the plant's :class:`~aircraft_models.jsbsim.compiled.JSBSimView`.
Where the view holds the FDM's pointers (:mod:`aircraft_models.jsbsim.native`), :func:`fly_native_kernel`
makes those calls itself, from one failure, gust or turbulence onset, or progress report to the next;
otherwise (or ``HARNESS_JSBSIM_NATIVE=0``) the loop makes them through the binding in Python. The compiled
call is the plant's envelope check, the one control step of both compiled loops
(:func:`harness.loop.step.control_step_kernel`: air data, sensors, controller, record, telemetry,
finiteness) and the plant's half of the step (:func:`aircraft_models.jsbsim.compiled.command_kernel`), in
the order :func:`harness.loop.pyloop.fly` and :meth:`~aircraft_models.jsbsim.plant.JSBSimPlant.step` do it.

:func:`plan` takes a started run (plant reset, layer started, controller reset, the failures due at the start
applied): NDI/SNAC-NDI of this package (with either corrector) or its SNAC and LQR regulators; failures fall
due at the steps the run's :class:`~harness.loop.layer.Layer` names and act through it, sensors and atmosphere
(the FDM's own: gusts and turbulence started at the start of each step, as the plant's step does). :func:`fly`
flies it and builds the :class:`~harness.loop.records.RunResult` that loop builds.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aircraft_models.jit import kernel
from aircraft_models.jsbsim import compiled as jsb
from aircraft_models.jsbsim import native
from aircraft_models.jsbsim.compiled import JSBSimView
from aircraft_models.plant import PlantError
from aircraft_models.states import LongitudinalState
from controllers import compiled
from controllers.compiled import N_CP, N_MODEL, N_RC, N_SNAC_C, N_ST, N_TRIM4, N_XS, ST_CMD_DE, ST_CMD_T
from harness.loop.records import (
    CHANNELS,
    PROGRESS_EVERY,
    Progress,
    RunResult,
    left_envelope_reason,
    non_finite_reason,
    plant_failed_reason,
    run_result,
)
from harness.loop.sensors import SensorStage, SensorTables
from harness.loop.step import (
    GO,
    INJECT_ELEVATOR,
    INJECT_THROTTLE,
    NON_FINITE,
    control_step_kernel,
    prepare_run,
    record_kernel,
)

# the loop's float array ``st``: the controller's state (controllers.compiled.ST_*), then the plant's
# (aircraft_models.jsbsim.compiled's S_*/R_*/O_* slots, from _PS on)
_PS = N_ST
# ``params``: the run's sizes and step, the controller's constants (controllers.compiled.CP_*), model, trim,
# scales, SNAC reference model and critic's Rc, then the plant's constants (jsbsim.compiled's C_*, from _PC on)
_N, _N_TEL, _ATM, _DT = range(4)
_CP = 4
_M = _CP + N_CP
_TRIM4 = _M + N_MODEL
_XS = _TRIM4 + N_TRIM4
_SNAC_C = _XS + N_XS
_RC = _SNAC_C + N_SNAC_C
_PC = _RC + N_RC
# ``rec``: a row a step; its columns: the log (records.CHANNELS, 12), the controller's telemetry, the plant's
# (jsbsim.compiled.PLANT_TELEMETRY, 6), the schedule the kernel reads (the reference (U, theta) and SNAC-NDI's
# commanded equilibrium (4)), then the layer's channels (the sensed signals, the wind: JSBPlan.layer_channels)
_N_PLANT_TEL = len(jsb.PLANT_TELEMETRY)
# step_kernel_jsbsim's answers besides harness.loop.step's GO, END and NON_FINITE: the state read has left the
# envelope; fly_native_kernel's besides those: JSBSim ended the simulation (its Run() answered false)
DIVERGED, STOPPED = 3, 4
_N_READS, _N_WRITES = len(jsb.READS), len(jsb.WRITES)


@kernel
def step_kernel_jsbsim(k, st, params, flat, shapes, rec, chans, specs, noise, hist, inj):
    """Control step ``k`` on the properties just read into ``st``: GO with the commands in the plant's O_*
    slots, END after the last row, DIVERGED (the state read has left the envelope; its row logged with
    the last command and reference) or NON_FINITE (the controller's command). ``chans``, ``specs``,
    ``noise``: the sensors' tables (:class:`harness.loop.sensors.SensorTables`), ``hist`` their true
    values, ``inj`` the run's injection table (:func:`harness.loop.step.control_step_kernel`). Few arguments:
    each costs the call from Python about 0.1 us."""
    n, n_tel, atm, dt = int(params[_N]), int(params[_N_TEL]), params[_ATM] != 0.0, params[_DT]
    cst, ps, pc = st[:_PS], st[_PS:], params[_PC:]
    js = 12 + n_tel + _N_PLANT_TEL  # the schedule's columns in rec
    U, W, Q, th, Udot, Qdot, de_a, T_a, wu, ww = jsb.observed_kernel(ps)
    log = rec.T
    if k > 0 and jsb.left_envelope_kernel(pc, ps):
        cmd_de, cmd_T = cst[ST_CMD_DE], cst[ST_CMD_T]  # the last command sent: the controller's, injected
        if inj[0] == INJECT_ELEVATOR:
            cmd_de = cmd_de + inj[k]
        elif inj[0] == INJECT_THROTTLE:
            cmd_T = cmd_T + inj[k]
        record_kernel(log, k, U, W, Q, th, de_a, T_a, cmd_de, cmd_T, rec[k - 1, js], rec[k - 1, js + 1], Udot, Qdot)
        return DIVERGED
    code, cmd_de, cmd_T = control_step_kernel(
        k, n, dt, (U, W, Q, th, Udot, Qdot, de_a, T_a), atm, (wu, ww), (rec[k, js], rec[k, js + 1]),
        params[_CP:_M], cst, params[_M:_TRIM4], params[_TRIM4:_XS], params[_XS:_SNAC_C], params[_SNAC_C:_RC], flat,
        shapes, params[_RC:_PC], rec[k, js + 2:js + 6], chans, specs, noise, hist, log, js + 6, rec[:, 12:12 + n_tel],
        inj)
    jsb.telemetry_kernel(ps, log[12 + n_tel:js], k)
    if code != GO:
        return code
    jsb.command_kernel(pc, ps, cmd_de, cmd_T, dt)
    return GO


@kernel
def fly_native_kernel(k0, k1, st, params, flat, shapes, rec, chans, specs, noise, hist, inj, table, nsub):
    """Control steps ``k0`` .. ``k1 - 1`` of :func:`fly`'s loop with JSBSim called from compiled code
    (:mod:`aircraft_models.jsbsim.native`, ``table`` its pointers): each step :func:`step_kernel_jsbsim` on the
    properties read, the commands written, ``nsub`` FDM steps, the properties read again, as the binding's
    loop does them. Returns the step it stopped at and GO (all flown: ``k1``), that step's answer, or STOPPED."""
    ps = st[_PS:]
    for k in range(k0, k1):
        code = step_kernel_jsbsim(k, st, params, flat, shapes, rec, chans, specs, noise, hist, inj)
        if code != GO:
            return k, code
        native.write(table, ps, jsb.O_ELEV, _N_READS, _N_WRITES)
        for _ in range(nsub):
            if not native.run(table):
                return k, STOPPED
        native.read(table, ps, jsb.R_U, _N_READS)
    return k1, GO


@dataclass
class JSBPlan:
    """A started JSBSim run as :func:`step_kernel_jsbsim`'s arrays."""

    n: int
    dt_s: float
    st: np.ndarray
    params: np.ndarray
    controller: compiled.CompiledController
    rec: np.ndarray
    sensors: SensorTables
    hist: np.ndarray  # every true value each sensor saw, signal units
    layer_channels: tuple[str, ...]
    view: JSBSimView
    inj: np.ndarray  # the injection table (harness.loop.step.NO_INJECTION for none)
    telemetry_names: tuple[str, ...]  # the controller's (with an injection's three after them)


class _ModelSink:
    """What :meth:`harness.loop.layer.Layer.update` calls on a model-error failure: the compiled controller's model."""

    def __init__(self, p: JSBPlan) -> None:
        self.plan = p

    def set_model(self, model) -> None:
        self.plan.controller.set_model(model)
        self.plan.params[_M:_TRIM4] = self.plan.controller.model


def plan(view: JSBSimView, controller, reference, duration_s: float, dt_s: float, layer=None) -> JSBPlan | None:
    """The started run as arrays, or None when this path cannot fly it exactly (see the module docstring).

    Parameters
    ----------
    view : the plant's ``compiled_view(dt_s)``, taken after the layer's start
    controller, reference, duration_s, dt_s, layer : the run

    Returns
    -------
    the :class:`JSBPlan`, or None
    """
    prepared = prepare_run(controller, reference, duration_s, dt_s)
    if prepared is None:
        return None
    cc, n, t, refs, eq, inj, telemetry_names = prepared
    n_tel = len(telemetry_names)
    sensors = layer.sensor_tables(dt_s, n) if layer else SensorStage((), dt_s, 0).tables(n)
    names = sensors.names
    atm = layer is not None and layer.atmosphere is not None
    if atm:
        names += ("wind_u_fps", "wind_w_fps")
    js = 12 + n_tel + _N_PLANT_TEL
    rec = np.full((n + 1, js + 6 + len(names)), np.nan)
    rec[:, js:js + 2] = refs
    rec[:, js + 2:js + 6] = eq
    params = np.zeros(_PC + len(view.constants))
    params[[_N, _N_TEL, _ATM, _DT]] = n, n_tel, atm, dt_s
    params[_CP:_PC] = np.concatenate([cc.cp, cc.model, cc.trim4, cc.xs, cc.snac_c, cc.rc])
    params[_PC:] = view.constants
    st = np.zeros(_PS + len(view.state))
    st[:_PS], st[_PS:] = cc.state, view.state
    view.refresh_faults(params[_PC:])  # the failures due at the start, applied since the view was taken
    return JSBPlan(n, dt_s, st, params, cc, rec, sensors, np.zeros((len(sensors.channels), n + 1)), names, view,
                   inj, telemetry_names)


def fly(p: JSBPlan, plant, controller_name: str, layer=None, progress: Callable[[int], None] | None = None
        ) -> RunResult:
    """Fly a plan; the RunResult :func:`harness.loop.pyloop.fly` builds for the same run.

    Parameters
    ----------
    p : the plan
    plant : the run's plant (failures act on it through the layer)
    controller_name : the run's controller
    layer : the run's layer, or None
    progress : the run's progress callback, or None

    Returns
    -------
    the :class:`~harness.loop.records.RunResult`
    """
    n, dt_s, st, params, rec, v = p.n, p.dt_s, p.st, p.params, p.rec, p.view
    cc = p.controller
    flat, shapes, n_tel, inj = cc.flat, cc.shapes, len(p.telemetry_names), p.inj
    t = np.arange(n + 1) * dt_s
    chans, specs, noise, hist = p.sensors.channels, p.sensors.entries, p.sensors.draws, p.hist
    ps, pc = st[_PS:], params[_PC:]
    # the command writes go through a memoryview of the same memory: its item access gives Python floats about
    # twice as fast as the array's (the reads are one struct pack into it: JSBSimView.read)
    psv: "memoryview[float]" = memoryview(ps)  # type: ignore[arg-type]  # an array exports its buffer
    read, write, run, substeps, disturb, envelope = v.read, v.write, v.run, v.substeps, v.disturb, v.envelope
    # the FDM called from compiled code where the binding allows, but for the steps that start a gust or the
    # turbulence (k_dist: the plant starts them in Python)
    table = v.native
    sink = _ModelSink(p)
    step = step_kernel_jsbsim
    ticks = Progress(progress, n)
    status, reason, k_end = "ok", "", n
    stopped, error, k = False, "", 0
    k_due = layer.next_failure_step(t, 1) if layer else n + 1
    k_dist = n + 1
    if disturb is not None:
        # the plant's clock at the start of each step, accumulated as its step keeps it (the onsets' times)
        t_plant = np.concatenate(([0.0], np.add.accumulate(np.full(n, dt_s))))
        k_dist = v.next_disturbance(t_plant, 0)
    read(psv)
    try:
        while k <= n:
            if k == k_due:  # failures fall due (or a timed one changes): the layer applies them
                if not envelope.violation(_state(ps)):  # a run that has left the envelope ends first
                    try:
                        layer.update(t[k], plant, sink)  # type: ignore[union-attr]
                    except PlantError as exc:
                        status, reason, k_end = "failed", plant_failed_reason(t[k], exc), k - 1
                        break
                    v.refresh_faults(pc)
                k_due = layer.next_failure_step(t, k + 1)  # type: ignore[union-attr]
            if table is not None and k != k_dist:  # to the next failure, onset or progress report, in one call
                end = min(k_due, k_dist, n + 1, k + PROGRESS_EVERY - k % PROGRESS_EVERY)
                k, code = fly_native_kernel(k, end, st, params, flat, shapes, rec, chans, specs, noise, hist, inj,
                                            table, len(substeps))
                if code == GO:
                    if ticks.due(k - 1) and not envelope.violation(_state(ps)):
                        ticks.passed()
                    continue
                stopped = code == STOPPED
            else:
                code = step(k, st, params, flat, shapes, rec, chans, specs, noise, hist, inj)
                if not code:
                    if disturb is not None:  # gusts and turbulence due at the start of this step (JSBSimPlant.step)
                        disturb(t_plant[k])
                        k_dist = v.next_disturbance(t_plant, k + 1)
                    write(psv)
                    try:
                        for _ in substeps:
                            if not run():  # False when JSBSim ends the simulation
                                stopped = True
                                break
                    except Exception as exc:  # the binding raises jsbsim.BaseError and plain RuntimeErrors
                        error = f"JSBSim raised at t = {v.sim_time():.3f} s: {type(exc).__name__}: {exc}"
                    if not (stopped or error):
                        read(psv)
                        if ticks.due(k) and not envelope.violation(_state(ps)):  # as the Python loop: a step kept
                            ticks.passed()
                        k += 1
                        continue
            # the run ends at step k: its last row logged (END), or it has diverged or the plant failed
            if code == DIVERGED:
                status, reason, k_end = "diverged", left_envelope_reason(t[k], envelope.violation(_state(ps))), k
            elif code == NON_FINITE:
                status, reason, k_end = "diverged", non_finite_reason(t[k]), k
            elif stopped or error:
                error = error or f"JSBSim stopped the simulation at t = {v.sim_time():.3f} s"
                status, reason, k_end = "failed", plant_failed_reason(t[k], error), k
            break
    finally:
        v.finish(ps, k)
    ticks.end(status)
    channels = {c: rec[:, i] for i, c in enumerate(CHANNELS)}
    js = 12 + n_tel + _N_PLANT_TEL
    channels.update({c: rec[:, js + 6 + i] for i, c in enumerate(p.layer_channels)})
    channels.update({f"plant_{c}": rec[:, 12 + n_tel + i] for i, c in enumerate(jsb.PLANT_TELEMETRY)})
    return run_result(controller_name, plant.name, dt_s, k_end, channels,
                      {c: rec[:, 12 + i] for i, c in enumerate(p.telemetry_names)}, status, reason)


def _state(ps: np.ndarray) -> LongitudinalState:
    """The longitudinal state read into the plant's slots of the loop's state."""
    return LongitudinalState(ps[jsb.R_U], ps[jsb.R_W], ps[jsb.R_Q], ps[jsb.R_TH])
