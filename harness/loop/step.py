"""One control step, compiled: what both compiled loops do between two plant steps.

:func:`control_step_kernel` is the controller's side of a step of :func:`harness.loop.pyloop.fly`, in its
order: the controller's view of the state (air data in wind, then the sensor chain,
:meth:`harness.loop.layer.Layer.sense`), the controller's step
(:func:`controllers.compiled.step_kernel`), the record of the logged channels
(:data:`harness.loop.records.CHANNELS`) and of what the layer logs (the sensed signals, the wind), the
controller's telemetry and the finiteness check of the command. The plant's side is each plant's
own: :func:`harness.loop.fastloop.fly_kernel` steps the analytic plant (RK4 and the wind) in the same
compiled call; :mod:`harness.loop.jsbloop` maps the command onto JSBSim's controls in a kernel of
:mod:`aircraft_models.jsbsim.compiled` and runs the FDM from Python.

The log is a channel a row, a column a step, the telemetry a step a row (the layout
:func:`controllers.compiled.telemetry_kernel` writes): a loop passes its own arrays or views of them
(JSBSim's loop keeps a row a step, and passes the log's transpose).
"""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from aircraft_models.jit import inline_kernel, kernel
from controllers import compiled
from controllers.base import Reference
from controllers.compiled import step_kernel, telemetry_kernel
from harness.loop.records import reference_table
from harness.loop.sensors import channel_sensed_kernel

__all__ = ["INJECTION_INPUTS", "INJECT_ELEVATOR", "INJECT_THROTTLE", "NO_INJECTION", "record_kernel",
           "control_step_kernel", "prepare_run"]

#: what :func:`control_step_kernel` says of the step: fly on (GO), the run's last step logged (END), or the
#: command is not finite (NON_FINITE: the run has diverged, this step logged)
GO, END, NON_FINITE = 0, 1, 2
#: the plant inputs a signal can be injected at (a broken loop's sweep, harness.analysis.sweep), by their code in
#: an injection table: ``inj[0]`` the input (0: none), ``inj[1 + k]`` the signal added to its command at step k
INJECT_ELEVATOR, INJECT_THROTTLE = 1.0, 2.0
INJECTION_INPUTS = {"elevator": INJECT_ELEVATOR, "throttle": INJECT_THROTTLE}
NO_INJECTION = np.zeros(1)


@kernel
def record_kernel(log, k, U, W, Q, th, de, T, cmd_de, cmd_T, rU, rth, Udot, Qdot):
    """Step ``k`` of :data:`harness.loop.records.CHANNELS` (display units) into ``log`` (a channel a row)."""
    log[0, k], log[1, k], log[2, k], log[3, k] = U, W, math.degrees(Q), math.degrees(th)
    log[4, k], log[5, k], log[6, k], log[7, k] = math.degrees(de), T, math.degrees(cmd_de), cmd_T
    log[8, k], log[9, k], log[10, k], log[11, k] = rU, math.degrees(rth), Udot, math.degrees(Qdot)


@inline_kernel
def control_step_kernel(k, n, dt, obs, atm, wind, ref, cp, st, m, trim4, xs, snac_c, flat, shapes, rc, eq,
                        chans, specs, noise, hist, log, jl, tel, inj):
    """Control step ``k`` of ``n`` (step ``dt`` s) on the plant's observation ``obs``: the true state and
    accelerations (U, W ft/s, Q rad/s, theta rad, Udot ft/s^2, Qdot rad/s^2) and achieved controls
    (elevator rad, thrust lbf), a tuple in that order.

    The controller sees U, W air-relative when the run has an atmosphere (``atm``; ``wind`` the body wind
    (u, w) ft/s of the last plant step), then through the sensors (``chans``, ``specs``, ``noise``:
    :class:`harness.loop.sensors.SensorTables`; ``hist`` each channel's true values so far).
    ``cp`` ... ``eq`` are the controller's arrays (:class:`controllers.compiled.CompiledController`, the
    model row and the commanded equilibrium of this step), ``ref`` the reference (U ft/s, theta rad).
    Writes column ``k`` of ``log`` (the 12 channels in its first rows, the sensed signals from row ``jl``
    on, then the wind when ``atm``) and row ``k`` of ``tel`` (the controller's telemetry, a step a row). ``inj``:
    an injection table (:data:`INJECTION_INPUTS`; :data:`NO_INJECTION`): its signal added to the command at that
    plant input, logged and sent as the command, and the injection, the command sent and the controller's own
    (``harness.analysis.sweep.InjectedController``'s telemetry) in the last three columns of ``tel``.
    Returns (GO, END or NON_FINITE, the elevator command rad, the thrust command lbf). Inlined into the
    loops, and fewer than 30 arguments: CPython passes a longer call as ``*args``, which numba cannot inline."""
    U, W, Q, th, Udot, Qdot, de_a, T_a = obs
    wu, ww = wind
    rU, rth = ref
    sU, sW, sQ, sth, sUd, sQd = U, W, Q, th, Udot, Qdot
    n_ch = chans.shape[0]
    if atm:  # air data (harness.loop.sensors.air_data)
        sU, sW = U - wu, W - ww
        log[jl + n_ch, k], log[jl + n_ch + 1, k] = wu, ww
    if n_ch:
        for c in range(n_ch):  # a signal has one channel: each reads the true value (no array a step)
            i, scale, ns = int(chans[c, 0]), chans[c, 1], int(chans[c, 2])
            true = sU if i == 0 else sW if i == 1 else sQ if i == 2 else sth if i == 3 else sUd if i == 4 else sQd
            hist[c, k] = true * scale
            v = channel_sensed_kernel(k * dt, hist, c, k + 1, specs, ns, noise, k)
            log[jl + c, k] = v
            v = v / scale
            if i == 0:
                sU = v
            elif i == 1:
                sW = v
            elif i == 2:
                sQ = v
            elif i == 3:
                sth = v
            elif i == 4:
                sUd = v
            else:
                sQd = v
    cmd_de, cmd_T = step_kernel(cp, st, m, trim4, xs, snac_c, flat, shapes, rc, eq, sU, sW, sQ, sth, sUd, sQd,
                                de_a, T_a, rU, rth, k == 0, dt)
    d = sent = returned = 0.0
    if inj[0] != 0.0:  # InjectedController.update's order: the controller's command, then the signal added
        d = inj[1 + k]
        if inj[0] == INJECT_ELEVATOR:
            returned = cmd_de
            cmd_de = cmd_de + d
            sent = cmd_de
        else:
            returned = cmd_T
            cmd_T = cmd_T + d
            sent = cmd_T
    record_kernel(log, k, U, W, Q, th, de_a, T_a, cmd_de, cmd_T, rU, rth, Udot, Qdot)
    telemetry_kernel(cp, st, tel, k)
    if inj[0] != 0.0:
        j = tel.shape[1] - 3
        tel[k, j], tel[k, j + 1], tel[k, j + 2] = d, sent, returned
    if k == n:
        return END, cmd_de, cmd_T
    if not (math.isfinite(cmd_de) and math.isfinite(cmd_T)):
        return NON_FINITE, cmd_de, cmd_T
    return GO, cmd_de, cmd_T


#: prepare_run's entry in a caller's memo, and the references it holds at most (each a few arrays of the run's
#: length: a batch of samples with a reference each keeps only the last few)
_MEMO, _MEMO_REFERENCES = "prepare_run", 8


def prepare_run(controller, reference: Callable[[float], Reference], duration_s: float, dt_s: float,
                shared: dict | None = None):
    """What both compiled loops take from a reset controller and the reference, or None when the
    controller has no compiled form or a command has no steady state (the Python loop then flies it).

    ``shared``: a memo kept by the caller over runs of one reference (the controllers of a scenario, a batch
    of a campaign's samples): the times and references are made once per reference object and step, and
    SNAC-NDI's equilibria once per reference and the model they are solved on (the model the controller
    was reset with). Read only by the loops, the arrays are shared.

    A controller with a signal injected at a plant input flies as the controller it wraps with the
    injection table (its ``injection_table(t)``: the wrapped controller and the table, or None where the
    compiled loops cannot inject: the Python loop flies it).

    Returns
    -------
    (the :class:`~controllers.compiled.CompiledController`, the step count n, the times (n+1), the
    references (n+1, 2), SNAC-NDI's commanded equilibria (n+1, 4), the injection table
    (:data:`NO_INJECTION` for none), the run's telemetry names), or None
    """
    n = int(round(duration_s / dt_s))
    names = tuple(controller.telemetry_names)
    inj = NO_INJECTION
    injected = getattr(type(controller), "injection_table", None)  # its own, not one a wrapper forwards
    if injected is not None:
        found = injected(controller, np.arange(n + 1) * dt_s)
        if found is None:
            return None
        controller, inj = found
    cc = compiled.prepare(controller)
    if cc is None:
        return None
    memo: dict = ({} if shared is None else shared).setdefault(_MEMO, {})
    key = (id(reference), n, dt_s)
    hit = memo.get(key)
    if hit is None or hit[0] is not reference:  # the object kept with its arrays: its id is not reused meanwhile
        if len(memo) >= _MEMO_REFERENCES:
            memo.clear()
        t = np.arange(n + 1) * dt_s
        hit = memo[key] = (reference, t, reference_table(reference, t), {})
    _, t, refs, equilibria = hit
    solved_on = getattr(controller, "snac_model", None)
    ekey = (int(cc.cp[compiled.CP_MODE]), id(solved_on))
    found = equilibria.get(ekey)
    if found is None or found[0] is not solved_on:
        found = equilibria[ekey] = (solved_on, compiled.commanded_equilibria(cc, refs))
    eq = found[1]
    if eq is None:
        return None
    return cc, n, t, refs, eq, inj, names
