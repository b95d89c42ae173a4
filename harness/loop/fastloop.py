"""The analytic closed loop in one compiled loop: the fast path of :func:`harness.loop.simulate.simulate`.

:func:`fly_kernel` flies the analytic plant (:func:`aircraft_models.analytic.step_into_kernel`, the wind of
:mod:`aircraft_models.wind`'s kernels) with NDI or SNAC-NDI, optionally with either bias corrector, or with a
regulator (SNAC, LQR), through the one control step of both compiled loops
(:func:`harness.loop.step.control_step_kernel`: air data, sensors, controller, record, telemetry), in the
order :func:`harness.loop.pyloop.fly` calls them. What is not state of the loop is prepared in Python by
:func:`plan` from the started run (the plant's :meth:`~aircraft_models.analytic.AnalyticPlant.compiled_view`,
the reset controller's arrays, :func:`controllers.compiled.prepare`): the references of every step, SNAC-NDI's
commanded equilibria, the failures applied by the run's layer at the steps it names (per-step indices into
small tables of plant constants, fault state and the controllers' model), and the random draws of the sensors
and the turbulence, from the generators the Python loop would use.

:func:`plan` says whether a run can take this path (NDI/SNAC-NDI of this package, its SNAC and LQR
regulators); anything else flies the Python loop. :func:`fly_batch` steps many planned runs together,
``prange`` over the cores; each row is the same computation as the run flown alone.
"""
from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aircraft_models.actuators import rate_limit_kernel
from aircraft_models.analytic import AnalyticPlant, AnalyticView, step_into_kernel
from aircraft_models.jit import kernel, parallel_kernel, prange
from aircraft_models.longitudinal import PARAMS, derivatives_kernel, engine_thrust_kernel
from aircraft_models.plant import Plant, violation_kernel
from aircraft_models.states import LongitudinalState
from aircraft_models.wind import dryden_step_kernel, gust_kernel, steady_wind_kernel
from controllers import compiled
from harness.loop.records import (
    CHANNELS,
    Progress,
    RunResult,
    left_envelope_reason,
    non_finite_reason,
    run_result,
)
from harness.loop.sensors import SensorStage
from harness.loop.step import END, NON_FINITE, control_step_kernel, prepare_run, record_kernel

# indices into the loop's constants ``pc``: the plant's actuators (analytic.ACTUATOR_COLUMNS) and step, then
# the layer's sizes and the steady wind and turbulence onset
(_WN2, _TZW, _INV_TAU, _DE_MIN, _DE_MAX, _T_MIN, _T_MAX, _RATE, _TWO_STAGE, _DT, _NSUB, _N_CH, _N_GUST, _ATM,
 _STEADY, _HEADWIND, _VERTICAL, _TURB, _TURB_AFTER, _N_PC) = range(20)
# the wind and the thrust's failure factor among the plant constants (aircraft_models.longitudinal.PARAMS)
_U_WIND, _W_WIND, _THRUST_SCALE = PARAMS.index("u_wind"), PARAMS.index("w_wind"), PARAMS.index("thrust_scale")
# the turbulence generator's state and matrices in ``turb`` (AnalyticWind.turbulence)
_N_TURB = 14
_SHAPES = 14  # the critic's shapes among fly_kernel's arguments (a batch shares one critic shape)
STATUS = ("ok", "diverged", "diverged")  # 1: the envelope, 2: a non-finite command


@dataclass
class Plan:
    """One run prepared for :func:`fly_kernel`: its arrays and what turns the output into a RunResult."""

    args: tuple
    n: int
    n_tel: int
    telemetry_names: tuple[str, ...]
    layer_channels: tuple[str, ...]  # the logged rows after records.CHANNELS: sensed signals, then the wind
    t: np.ndarray | None = None  # the step times 0..n (prepare_run's, shared by the runs of one reference)


class _ModelRows:
    """What :meth:`harness.loop.layer.Layer.update` calls on a model-error failure: a new row of the
    controllers' model table."""

    def __init__(self, cc: compiled.CompiledController) -> None:
        self.cc, self.rows = cc, [cc.model.copy()]

    def set_model(self, model) -> None:
        self.rows.append(self.cc.model_row(model))


def plan(view: AnalyticView, plant: Plant, controller, reference, duration_s: float, dt_s: float,
         layer=None, shared: dict | None = None) -> Plan | None:
    """The started run (plant reset, layer started, controller reset, failures due at 0 applied; ``view``
    the plant's view before those) as fly_kernel's arguments, or None when this path cannot fly it
    exactly. Past the None answers it applies the run's failures to ``plant`` and ``controller``'s model
    table through ``layer``: the run is then this path's.

    Parameters
    ----------
    view : ``plant.compiled_view(dt_s)`` taken after the layer's start, before the failures due at 0
    plant, controller, reference, duration_s, dt_s, layer : the run
    shared : the memo of :func:`harness.loop.step.prepare_run`, kept by the caller over runs of one reference

    Returns
    -------
    the :class:`Plan`, or None
    """
    assert isinstance(plant, AnalyticPlant), "an AnalyticView is an AnalyticPlant's"
    prepared = prepare_run(controller, reference, duration_s, dt_s, shared)
    if prepared is None:
        return None
    cc, n, t, refs, eq, inj, telemetry_names = prepared
    # the failures: the plant's rows from the view's on, each applied where the layer applies it
    p_rows, f_rows, p_at = [view.p], [view.fault_row], [0]
    models = _ModelRows(cc)
    m_at = [0]
    faults = view.faults

    def take(k: int) -> None:
        nonlocal faults
        if plant.faults is not faults:
            faults = plant.faults
            p, f = plant.fault_rows()
            p_rows.append(p)
            f_rows.append(f)
            p_at.append(k)
        if len(models.rows) > len(m_at):
            m_at.append(k)

    take(0)  # what fell due at 0, applied at the start
    if layer:
        k = layer.next_failure_step(t, 1)
        while k <= n:
            layer.update(float(t[k]), plant, models)
            take(k)
            k = layer.next_failure_step(t, k + 1)
    pidx, midx = _indices(p_at, n), _indices(m_at, n)
    a = view.actuators
    pc = np.zeros(_N_PC)
    pc[[_WN2, _TZW, _INV_TAU, _DE_MIN, _DE_MAX, _T_MIN, _T_MAX, _RATE, _TWO_STAGE]] = a
    pc[[_DT, _NSUB]] = dt_s, view.substeps
    sensors = layer.sensor_tables(dt_s, n) if layer else SensorStage((), dt_s, 0).tables(n)
    names = sensors.names
    gusts, turb, tnoise = np.zeros((0, 4)), np.zeros(_N_TURB), np.zeros((0, 3))
    w = view.wind
    if w is not None:
        pc[_ATM] = 1.0
        if w.steady is not None:
            pc[[_STEADY, _HEADWIND, _VERTICAL]] = 1.0, *w.steady
        gusts = w.gusts
        if w.turbulence is not None:
            pc[[_TURB, _TURB_AFTER]] = 1.0, w.turbulence_after_s
            turb, tnoise = w.turbulence, w.draws(n)
        names += ("wind_u_fps", "wind_w_fps")
    pc[[_N_CH, _N_GUST]] = len(sensors.channels), len(gusts)
    n_tel = len(telemetry_names)
    args = (pc, view.x, view.limits, np.array(p_rows), np.array(f_rows), pidx, cc.cp, cc.state,
            np.array(models.rows), midx, cc.trim4, cc.xs, cc.snac_c, cc.flat, cc.shapes, cc.rc, refs, eq,
            sensors.channels, sensors.entries, sensors.draws, gusts, turb, tnoise, inj, n, n_tel)
    return Plan(args, n, n_tel, telemetry_names, names, t)


def _indices(starts: list[int], n: int) -> np.ndarray:
    """Per step 0..n the index of the last table row whose first step (``starts``, ascending) it has reached."""
    idx = np.zeros(n + 1, np.int64)
    for i, k in enumerate(starts):
        idx[k:] = i
    return idx


@kernel
def fly_kernel(pc, x0, limits, P, FT, pidx, cp, st0, M, midx, trim4, xs, snac_c, flat, shapes, rc, refs, eq,
               chans, specs, noise, gusts, turb, tnoise, inj, n, n_tel):
    """One closed loop of :func:`harness.loop.pyloop.fly` on the analytic plant, compiled.

    Returns the log (12 + layer channels, n+1): :data:`harness.loop.records.CHANNELS`, then the sensed
    signals and the wind (:attr:`Plan.layer_channels`); the controller telemetry (n_tel, n+1) (a
    channel per row: contiguous, as the scoring and metrics read them); the status (0 ok, 1 envelope
    left, 2 non-finite command) and the last logged step."""
    n_ch, n_gust = int(pc[_N_CH]), int(pc[_N_GUST])
    atm, steady, turbulent = pc[_ATM] != 0.0, pc[_STEADY] != 0.0, pc[_TURB] != 0.0
    log = np.full((12 + n_ch + (2 if atm else 0), n + 1), np.nan)
    tel = np.full((n_tel, n + 1), np.nan)
    tel_steps = tel.T  # the controller's telemetry writes a step a row
    hist = np.zeros((n_ch, n + 1))  # every true value each sensor saw, signal units
    st = st0.copy()
    dt, nsub = pc[_DT], int(pc[_NSUB])
    x = x0.copy()
    de_lim = x0[4]
    pi = 0  # healthy until the schedule's first entry acts
    p = P[0].copy()  # the plant constants in force, with the wind of the step
    stuck, offset, rate = FT[0, 0] != 0.0, FT[0, 1], FT[0, 2]
    T_p = engine_thrust_kernel(p, x[6], x[0])  # the propeller's thrust
    d = derivatives_kernel(p, x[0], x[1], x[2], x[3], x[4] + offset, T_p)
    U, W, Q, th, Udot, Qdot = x[0], x[1], x[2], x[3], d[0], d[2]
    de_a, T_a = x[4] + offset, T_p * P[pi, _THRUST_SCALE]
    wu, ww = 0.0, 0.0  # the wind of the last plant step (none before the first), body axes
    tu, tx0, tx1 = turb[0], turb[1], turb[2]
    t_plant = 0.0  # the plant's own clock, accumulated step by step as AnalyticPlant keeps it
    status, k_end = 0, n
    for k in range(n + 1):
        if pidx[k] != pi:  # a failure acts from this step on the plant (AnalyticPlant.set_faults)
            if FT[pidx[k], 0] != 0.0 and FT[pi, 0] == 0.0:  # the elevator sticks now: where it is, or there
                if FT[pidx[k], 3] != 0.0:
                    x[4] = FT[pidx[k], 4]
                x[5] = 0.0
            pi = pidx[k]
            stuck, offset, rate = FT[pi, 0] != 0.0, FT[pi, 1], FT[pi, 2]
            p[:] = P[pi]
            p[_U_WIND], p[_W_WIND] = wu, ww
        code, cmd_de, cmd_T = control_step_kernel(
            k, n, dt, (U, W, Q, th, Udot, Qdot, de_a, T_a), atm, (wu, ww), (refs[k, 0], refs[k, 1]),
            cp, st, M[midx[k]], trim4, xs, snac_c, flat, shapes, rc, eq[k], chans, specs, noise, hist, log, 12,
            tel_steps, inj)
        if code == END:
            break
        if code == NON_FINITE:
            status, k_end = 2, k
            break
        if atm:  # BodyWind.at: the wind of this step, from the plant's clock and pitch
            wu, ww = 0.0, 0.0
            if steady:
                su, sw = steady_wind_kernel(pc[_HEADWIND], pc[_VERTICAL], x[3])
                wu += su
                ww += sw
            for g in range(n_gust):
                gu, gw = gust_kernel(t_plant, gusts[g, 0], gusts[g, 1], gusts[g, 2], gusts[g, 3])
                wu += gu
                ww += gw
            if turbulent:
                ut, wt, tu, tx0, tx1 = dryden_step_kernel(tu, tx0, tx1, turb[3], turb[4], turb[5:9].reshape((2, 2)),
                                                          turb[9:13].reshape((2, 2)), turb[13:15], tnoise[k, 0],
                                                          tnoise[k, 1], tnoise[k, 2])
                if t_plant + 1e-9 >= pc[_TURB_AFTER]:
                    wu += ut
                    ww += wt
            p[_U_WIND], p[_W_WIND] = wu, ww
        t_plant += dt
        # the plant step: rate limiter, clipped thrust, RK4 with servo sub-steps (Eqs. 1-2, 40-41)
        de_lim = rate_limit_kernel(de_lim, cmd_de, rate * dt)
        step_into_kernel(p, x, x, de_lim, min(max(cmd_T, pc[_T_MIN]), pc[_T_MAX]), dt, nsub, pc[_WN2], pc[_TZW],
                         pc[_INV_TAU], pc[_TWO_STAGE] != 0.0, pc[_DE_MIN], pc[_DE_MAX], stuck, offset)
        U, W, Q, th = x[0], x[1], x[2], x[3]
        T_p = engine_thrust_kernel(p, x[6], U)
        de_a, T_a = x[4] + offset, T_p * P[pi, _THRUST_SCALE]
        if violation_kernel((limits[0], limits[1], limits[2], limits[3], limits[4]), U, W, Q, th) != 0:
            status, k_end = 1, k + 1
            record_kernel(log, k + 1, U, W, Q, th, de_a, T_a, cmd_de, cmd_T, refs[k, 0], refs[k, 1], np.nan, np.nan)
            break
        d = derivatives_kernel(p, U, W, Q, th, de_a, T_p)
        Udot, Qdot = d[0], d[2]
    return log, tel, status, k_end


def result(p: Plan, out, controller_name: str, plant, dt_s: float,
           progress: Callable[[int], None] | None = None) -> RunResult:
    """The RunResult of a flown plan (:func:`harness.loop.records.run_result`); the run's progress reported.

    Parameters
    ----------
    p : the flown plan
    out : what :func:`fly` returned for it
    controller_name, plant, dt_s : the run's
    progress : the run's progress callback, or None

    Returns
    -------
    the :class:`~harness.loop.records.RunResult`
    """
    log, tel, status, k_end = out
    reason = ""
    if status == 1:
        s = LongitudinalState(*(float(v) for v in log[:4, k_end]))
        s = LongitudinalState(s.U, s.W, math.radians(s.Q), math.radians(s.theta))
        reason = left_envelope_reason(k_end * dt_s, plant.envelope.violation(s))
    elif status == 2:
        reason = non_finite_reason(k_end * dt_s)
    channels = {c: log[i] for i, c in enumerate(CHANNELS)}
    channels.update({c: log[12 + i] for i, c in enumerate(p.layer_channels)})
    Progress(progress, p.n).flown(STATUS[status], k_end - 1 if status == 1 else k_end)
    return run_result(controller_name, plant.name, dt_s, k_end, channels,
                      {c: tel[i] for i, c in enumerate(p.telemetry_names)}, STATUS[status], reason, p.t)


def fly(p: Plan):
    """Fly one plan: (log, tel, status, k_end)."""
    return fly_kernel(*p.args)


@parallel_kernel
def _batch_kernel(pc, x0s, limits, P, FT, pidx, cp, st, M, midx, trim4, xs, snac_c, flat, shapes, rc, refs, eq,
                  chans, specs, noise, gusts, turb, tnoise, inj, n, n_tel, logs, tels, status, k_end):
    for i in prange(pc.shape[0]):
        log, tel, s, ke = fly_kernel(pc[i], x0s[i], limits[i], P[i], FT[i], pidx[i], cp[i], st[i], M[i], midx[i],
                                     trim4[i], xs[i], snac_c[i], flat[i], shapes[i], rc[i], refs[i], eq[i],
                                     chans[i], specs[i], noise[i], gusts[i], turb[i], tnoise[i], inj[i], n,
                                     n_tel)
        logs[i, :log.shape[0]], tels[i], status[i], k_end[i] = log, tel, s, ke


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

    if any(p.args[_SHAPES].shape != plans[0].args[_SHAPES].shape for p in plans):
        raise ValueError("a batch needs critics of one shape")
    cols = [stack(i) for i in range(_SHAPES + 11)]  # the arrays; then n, n_tel
    b = len(plans)
    rows = [12 + len(p.layer_channels) for p in plans]
    logs, tels = np.empty((b, max(rows), n + 1)), np.empty((b, n_tel, n + 1))
    status, k_end = np.empty(b, np.int64), np.empty(b, np.int64)
    _batch_kernel(*cols, n, n_tel, logs, tels, status, k_end)
    return [(logs[i, :rows[i]], tels[i], int(status[i]), int(k_end[i])) for i in range(b)]


class BatchCollector:
    """Steps the fast-path runs of several threads together: each thread flies its samples through
    the ordinary :func:`harness.run.run_scenario`; its :func:`harness.loop.simulate.simulate` hands the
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
            groups.setdefault((p.n, p.n_tel, p.args[_SHAPES].shape), []).append(slot)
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


#: the BatchCollector of the batch this thread flies in, if any. Per thread, not one global: two batches
#: flown at once (a dask worker with several threads) must each step only their own threads' runs.
_LOCAL = threading.local()


def fly_or_submit(p: Plan):
    """:func:`fly`, or through the :class:`BatchCollector` of this thread's batch (see :func:`batched`)."""
    c: BatchCollector | None = getattr(_LOCAL, "collector", None)
    return c.submit(p) if c is not None else fly(p)


def batched(jobs: list, work) -> list:
    """Run ``work(job)`` for every job in its own thread, their fast-path runs stepping together;
    returns the results in order."""
    if len(jobs) < 2:
        return [work(j) for j in jobs]
    collector = BatchCollector(len(jobs))
    results: list = [None] * len(jobs)

    def run(i: int) -> None:
        _LOCAL.collector = collector
        try:
            results[i] = work(jobs[i])
        finally:
            collector.leave()

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(jobs))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    return results
