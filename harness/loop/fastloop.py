"""The analytic closed loop in one compiled loop: the fast path of :func:`harness.loop.simulate.simulate`.

:func:`fly_kernel` flies the analytic plant (:func:`aircraft_models.analytic.step_kernel`) with NDI
or SNAC-NDI, optionally with either bias corrector (one :func:`controllers.compiled.step_kernel` a
step), and the run's layer: failures, sensors (:func:`harness.loop.sensors.sensor_chain_kernel`, air
data in wind) and atmosphere (:mod:`aircraft_models.wind`'s kernels), each the kernel the Python
loop calls too, in the order :func:`harness.loop.simulate.simulate` calls them. What is not state of the
loop is prepared in Python from the existing objects (after their ``reset``): the references of
every step, SNAC-NDI's commanded equilibria, the failure schedule flown on a shadow plant (per-step
indices into small tables of plant constants, fault state and the controllers' model), and the
random draws of the sensors and the turbulence, from the generators the Python layer would use.

:func:`plan` says whether a run can take this path (the analytic plant, NDI/SNAC-NDI of this
package); anything else flies the Python loop. :func:`fly_batch` steps many planned runs together,
``prange`` over the cores; each row is the same computation as the run flown alone.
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
from aircraft_models.wind import BodyWind, dryden_step_kernel, gust_kernel, steady_wind_kernel
from controllers import compiled
from controllers.ndi import NDIInversion
from harness.loop.sensors import SIGNALS, SensorStage, sensor_chain_kernel
from harness.loop.simulate import ReferenceSchedule

# indices into the loop's constants ``pc``: the plant's actuators and step, then the layer's sizes and
# the steady wind and turbulence onset
(_WN2, _TZW, _INV_TAU, _DE_MIN, _DE_MAX, _T_MIN, _T_MAX, _RATE, _DT, _NSUB, _N_CH, _N_GUST, _ATM, _STEADY,
 _HEADWIND, _VERTICAL, _TURB, _TURB_AFTER, _N_PC) = range(19)
# the turbulence generator's state and matrices in ``turb``: u, x (2), a_u, b_u, Ad (4), Ld (4), C (2)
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
    layer_channels: tuple[str, ...]  # the logged rows after simulate.CHANNELS: sensed signals, then the wind


def plan(plant, controller, model, trim, initial, reference, duration_s: float, dt_s: float,
         layer=None) -> Plan | None:
    """The run as fly_kernel's arguments, or None when this path cannot fly it exactly."""
    if type(plant) is not AnalyticPlant:
        return None
    n = int(round(duration_s / dt_s))
    t = np.arange(n + 1) * dt_s
    plant.reset(trim, initial)
    controller.reset(model, plant._observe(plant._x))  # reset reads nothing of the observation's state
    cc = compiled.prepare(controller)
    if cc is None:
        return None
    inv: NDIInversion = controller._inv
    act, dyn = plant.act, plant.dyn
    # the failure schedule on a shadow plant: plant constants and fault state per step, the controllers' model
    p_rows, f_rows, pidx = [dyn.p.copy()], [(0.0, 0.0, act.rate, 0.0, 0.0)], np.zeros(n + 1, np.int64)
    m_rows, midx = [cc.model.copy()], np.zeros(n + 1, np.int64)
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
                pidx[k:k2], midx[k:k2] = len(p_rows) - 1, len(m_rows) - 1
                k = k2
                if k > n:
                    break
            faults, aircraft = schedule.update(float(t[k]))
            if aircraft is not None:
                m_rows.append(compiled.model_row(layer.model_for(aircraft), inv.inverse, inv.pitch_rate_feedback))
            if faults is not None:
                was = shadow.faults.elevator_stuck
                shadow.set_faults(faults)
                stick = 0.0 if was or not faults.elevator_stuck else (
                    1.0 if faults.elevator_stuck_rad is None else 2.0)
                p_rows.append(shadow.dyn.p.copy())
                f_rows.append((float(faults.elevator_stuck), float(faults.elevator_offset_rad),
                               min(act.rate, faults.elevator_rate_limit_rad_s), stick,
                               float(faults.elevator_stuck_rad or 0.0)))
            pidx[k], midx[k] = len(p_rows) - 1, len(m_rows) - 1
            k += 1
    refs = _references(reference, t)
    eq = compiled.commanded_equilibria(cc, refs)
    if eq is None:
        return None
    pc = np.zeros(_N_PC)
    pc[[_WN2, _TZW, _INV_TAU, _DE_MIN, _DE_MAX, _T_MIN, _T_MAX, _RATE, _DT, _NSUB]] = (
        act.wn2, act.two_zeta_wn, act.inv_tau, act.de_min, act.de_max, act.T_min, act.T_max, act.rate, dt_s,
        substeps(dt_s, act.wn))
    chans, specs, noise, names = _sensors(layer, dt_s, n)
    gusts, turb, tnoise = np.zeros((0, 4)), np.zeros(_N_TURB), np.zeros((0, 3))
    atm = layer.atmosphere if layer else None
    if atm is not None:  # as Layer.start gives it the plant: its seed, the trim's airspeed and altitude
        wind = BodyWind(atm, layer.airspeed_fps, layer.altitude_ft, dt_s,
                        np.random.SeedSequence(layer.seed, spawn_key=(0,)))
        pc[_ATM] = 1.0
        if atm.wind is not None:
            pc[[_STEADY, _HEADWIND, _VERTICAL]] = 1.0, atm.wind.headwind_fps, atm.wind.vertical_fps
        gusts = np.array([(g.time_s, g.length_s, g.u_fps, g.w_fps) for g in atm.gusts]).reshape(-1, 4)
        if wind.turb is not None:
            g = wind.turb
            pc[[_TURB, _TURB_AFTER]] = 1.0, atm.turbulence.after_s  # type: ignore[union-attr]
            turb = np.array([g.u, *g.x, g.a_u, g.b_u, *g.Ad.ravel(), *g.Ld.ravel(), *g.C])
            tnoise = g.rng.standard_normal((n, 3))  # three draws a plant step, as DrydenGenerator.sample
        names += ("wind_u_fps", "wind_w_fps")
    pc[[_N_CH, _N_GUST]] = len(chans), len(gusts)
    n_tel = len(cc.telemetry_names)
    args = (pc, plant._x.copy(), np.array(plant.envelope.limits), np.array(p_rows), np.array(f_rows), pidx,
            cc.cp, cc.state, np.array(m_rows), midx, cc.trim4, cc.xs, cc.snac_c, cc.flat, cc.shapes, cc.rc, refs,
            eq, chans, specs, noise, gusts, turb, tnoise, n, n_tel)
    return Plan(args, n, n_tel, cc.telemetry_names, names)


def _sensors(layer, dt_s: float, n: int):
    """The layer's sensors as fly_kernel's tables: per channel (signal index, scale, entries), the
    entries (:func:`harness.loop.sensors.spec_rows`), every sense call's unit draws (n + 1 calls, from the
    generators :class:`~harness.loop.sensors.SensorStage` makes), and the logged channel names."""
    stage = SensorStage(layer.sensor_specs if layer else (), dt_s, layer.seed if layer else 0)
    chs = list(stage.channels.items())
    width = max((len(ch.rngs) for _, ch in chs), default=0)
    chans, specs, noise = np.zeros((len(chs), 3)), np.zeros((len(chs), width, 5)), np.zeros((len(chs), width, n + 1))
    for c, (_, ch) in enumerate(chs):
        chans[c] = ch.index, ch.scale, len(ch.rngs)
        specs[c, :len(ch.rngs)] = ch.specs
        for i, rng in enumerate(ch.rngs):
            if ch.specs[i, 1] > 0:
                noise[c, i] = rng.standard_normal(n + 1)
    return chans, specs, noise, tuple(SIGNALS[sig][2] for sig, _ in chs)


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
def fly_kernel(pc, x0, limits, P, FT, pidx, cp, st0, M, midx, trim4, xs, snac_c, flat, shapes, rc, refs, eq,
               chans, specs, noise, gusts, turb, tnoise, n, n_tel):
    """One closed loop of :func:`harness.loop.simulate.simulate` on the analytic plant, compiled.

    Returns the log (12 + layer channels, n+1): :data:`harness.loop.simulate.CHANNELS`, then the sensed
    signals and the wind (:attr:`Plan.layer_channels`); the controller telemetry (n_tel, n+1) (a
    channel per row: contiguous, as the scoring and metrics read them); the status (0 ok, 1 envelope
    left, 2 non-finite command) and the last logged step."""
    n_ch, n_gust = int(pc[_N_CH]), int(pc[_N_GUST])
    atm, steady, turbulent = pc[_ATM] != 0.0, pc[_STEADY] != 0.0, pc[_TURB] != 0.0
    log = np.full((12 + n_ch + (2 if atm else 0), n + 1), np.nan)
    tel = np.full((n_tel, n + 1), np.nan)
    hist = np.zeros((n_ch, n + 1))  # every true value each sensor saw, signal units
    st = st0.copy()
    dt, nsub = pc[_DT], int(pc[_NSUB])
    x = x0.copy()
    de_lim = x0[4]
    pi = 0  # healthy until the schedule's first entry acts
    p = P[0].copy()  # the plant constants in force, with the wind of the step
    stuck, offset, rate = FT[0, 0] != 0.0, FT[0, 1], FT[0, 2]
    d = derivatives_kernel(p, x[0], x[1], x[2], x[3], x[4] + offset, x[6])
    U, W, Q, th, Udot, Qdot, de_a, T_a = x[0], x[1], x[2], x[3], d[0], d[2], x[4] + offset, x[6] * P[pi, 22]
    wu, ww = 0.0, 0.0  # the wind of the last plant step (none before the first), body axes
    tu, tx0, tx1 = turb[0], turb[1], turb[2]
    t_plant = 0.0  # the plant's own clock, accumulated step by step as AnalyticPlant keeps it
    vals = np.empty(6)
    status, k_end = 0, n
    for k in range(n + 1):
        if pidx[k] != pi:  # a failure acts from this step on the plant
            pi = pidx[k]
            if FT[pi, 3] != 0.0:
                if FT[pi, 3] == 2.0:
                    x[4] = FT[pi, 4]
                x[5] = 0.0
            stuck, offset, rate = FT[pi, 0] != 0.0, FT[pi, 1], FT[pi, 2]
            p[:] = P[pi]
            p[25], p[26] = wu, ww
        tk = k * dt
        # what the controller sees (Layer.sense): U, W air-relative in wind, then the sensors
        vals[0], vals[1], vals[2], vals[3], vals[4], vals[5] = U, W, Q, th, Udot, Qdot
        if atm:
            vals[0], vals[1] = U - wu, W - ww
        for c in range(n_ch):
            i, scale, ns = int(chans[c, 0]), chans[c, 1], int(chans[c, 2])
            hist[c, k] = vals[i] * scale
            v = sensor_chain_kernel(tk, hist[c], k + 1, specs[c, :ns], noise[c, :ns, k])
            log[12 + c, k] = v
            vals[i] = v / scale
        if atm:
            log[12 + n_ch, k], log[13 + n_ch, k] = wu, ww
        rU, rth = refs[k, 0], refs[k, 1]
        cmd_de, cmd_T = compiled.step_kernel(cp, st, M[midx[k]], trim4, xs, snac_c, flat, shapes, rc, eq[k],
                                             vals[0], vals[1], vals[2], vals[3], vals[4], vals[5], de_a, T_a,
                                             rU, rth, k == 0, dt)
        _record(log, k, U, W, Q, th, de_a, T_a, cmd_de, cmd_T, rU, rth, Udot, Qdot)
        compiled.telemetry_kernel(cp, st, tel.T, k)
        if k == n:
            break
        if not (math.isfinite(cmd_de) and math.isfinite(cmd_T)):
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
            p[25], p[26] = wu, ww
        t_plant += dt
        # the plant step: rate limiter, clipped thrust, RK4 with servo sub-steps (Eqs. 1-2, 40-41)
        de_lim = rate_limit_kernel(de_lim, cmd_de, rate * dt)
        x = step_kernel(p, x, de_lim, min(max(cmd_T, pc[_T_MIN]), pc[_T_MAX]), dt, nsub, pc[_WN2], pc[_TZW],
                        pc[_INV_TAU], pc[_DE_MIN], pc[_DE_MAX], stuck, offset)
        U, W, Q, th = x[0], x[1], x[2], x[3]
        de_a, T_a = x[4] + offset, x[6] * P[pi, 22]
        if violation_kernel((limits[0], limits[1], limits[2], limits[3], limits[4]), U, W, Q, th) != 0:
            status, k_end = 1, k + 1
            _record(log, k + 1, U, W, Q, th, de_a, T_a, cmd_de, cmd_T, rU, rth, np.nan, np.nan)
            break
        d = derivatives_kernel(p, U, W, Q, th, de_a, x[6])
        Udot, Qdot = d[0], d[2]
    return log, tel, status, k_end


@kernel
def _record(log, k, U, W, Q, th, de, T, cmd_de, cmd_T, rU, rth, Udot, Qdot):
    """Step ``k`` of :data:`harness.loop.simulate.CHANNELS` (display units) into ``log`` (a channel a row)."""
    log[0, k], log[1, k], log[2, k], log[3, k] = U, W, math.degrees(Q), math.degrees(th)
    log[4, k], log[5, k], log[6, k], log[7, k] = math.degrees(de), T, math.degrees(cmd_de), cmd_T
    log[8, k], log[9, k], log[10, k], log[11, k] = rU, math.degrees(rth), Udot, math.degrees(Qdot)


def result(p: Plan, out, controller_name: str, plant, dt_s: float):
    """The RunResult of a flown plan, as :func:`harness.loop.simulate.simulate` builds it."""
    from harness.loop.simulate import CHANNELS, RunResult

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
    channels = {c: log[i, :m] for i, c in enumerate(CHANNELS)}
    channels.update({c: log[12 + i, :m] for i, c in enumerate(p.layer_channels)})
    return RunResult(controller_name, plant.name, t[:m], channels,
                     {c: tel[i, :m] for i, c in enumerate(p.telemetry_names)}, STATUS[status], reason,
                     float(t[max(k_end, 0)]))


def fly(p: Plan):
    """Fly one plan: (log, tel, status, k_end)."""
    return fly_kernel(*p.args)


@parallel_kernel
def _batch_kernel(pc, x0s, limits, P, FT, pidx, cp, st, M, midx, trim4, xs, snac_c, flat, shapes, rc, refs, eq,
                  chans, specs, noise, gusts, turb, tnoise, n, n_tel, logs, tels, status, k_end):
    for i in prange(pc.shape[0]):
        log, tel, s, ke = fly_kernel(pc[i], x0s[i], limits[i], P[i], FT[i], pidx[i], cp[i], st[i], M[i], midx[i],
                                     trim4[i], xs[i], snac_c[i], flat[i], shapes[i], rc[i], refs[i], eq[i],
                                     chans[i], specs[i], noise[i], gusts[i], turb[i], tnoise[i], n, n_tel)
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
    cols = [stack(i) for i in range(_SHAPES + 10)]  # the arrays; then n, n_tel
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
