"""Per-run handling-quality metrics in physical units, from a run's logged channels.

Numbers only: the limits they are judged against live in :mod:`harness.judge.verdicts`. Every
metric name ends in its unit (``_s``, ``_deg``, ``_fps``, ``_dps``, ``_pct``, ``_g``,
``_fraction``, ``_count``...). A metric that cannot be measured on a run (no commanded step,
a run too short for a settled final window, no such telemetry) is absent, not zero.

Step responses
    Every commanded step (and a regulation from a non-zero initial offset, read as a step at
    t = 0 from the initial value to the reference) is measured from its time to the next
    command on the same channel or the end of the run: rise time 10-90 %, settling time into a
    band of 5 % of the step or :data:`SETTLING_FLOOR` (whichever is wider), overshoot in % of
    the step. A channel's unsuffixed metric (``settling_time_theta_s``) is the worst of its
    steps; with several steps each also has ``..._step<k>_...``. A step whose response has not
    settled when the run ends has settling time NaN and ``settling_observed_<ch>[_step<k>]_s``,
    the time it was watched (step to end of run): :mod:`harness.judge.verdicts` fails it only when that
    exceeds the limit (a run that ends sooner has not shown whether it settles). One cut short by
    the next command is left out of the worst-of.

Air-relative velocity
    The controllers track airspeed (they sense U, W air-relative: :func:`harness.loop.sensors.air_data`),
    so with wind logged (``wind_u_fps``, ``wind_w_fps``) the U metrics and the angle of attack are
    measured on ``U - u_wind``, ``W - w_wind``; without wind these are the logged U, W.

Final window and oscillation
    Over the final window (:func:`final_window`: the last ``window_s`` seconds, starting no
    earlier than ``settle_s`` after the last command, failure or discrete gust) the peak to peak and RMS
    (about the mean) of theta, U, Q the elevator command and the normal load factor, the steady-state tracking errors,
    and :func:`harness.judge.detector.detect_oscillation`: the sustained periodic component of each signal, which
    sensor noise and turbulence do not mimic.

Final window, whatever the detector says (:func:`final_window_metrics`)
    ``final_swing_<theta|Q|elevator_cmd>_<unit>``: the peak to peak about the window's least-squares
    line (a slow convergence is the line; a swing, periodic or not, is what is left);
    ``mean_error_<ch>``, signed, with ``mean_error_se_<ch>``, its standard error by batch means
    (:data:`BATCHES` batches), and ``tracking_offset_<ch>`` = max(0, |mean| - 3 se): the offset the
    window's own fluctuation (turbulence, noise) cannot explain (in turbulence the airspeed's standard
    error is at least the one the Dryden gust predicts, :func:`gust_mean_se`: a 10 s window holds too few
    of its 6 s correlation times for batch means to see it); ``rms_error_<ch>`` about the command;
    ``thrust_limited_final_fraction`` (thrust command at zero or the ceiling) and
    ``elevator_limited_final_fraction`` (surface on a stop).
    In turbulence (:class:`GustIntensity`) ``gust_rms_theta_ratio_nd`` is the pitch
    error's RMS over the gust's own angle of attack sigma_w / V, and ``gust_rms_U_ratio_nd`` the airspeed
    error's RMS over sigma_u.

Surface chatter (:func:`chatter_time`)
    ``elevator_chatter_s``: over the whole run, the time the elevator command, averaged over
    :data:`CHATTER_SMOOTH_S`, spends reversing faster than :data:`CHATTER_HALF_PERIOD_S` per half cycle
    by more than :data:`CHATTER_HYSTERESIS_DEG` (turning points counted with that hysteresis).

Actuators, loads, controller internals and costs: see :func:`run_metrics`.

Speed
    Judging a run costs a small fraction of its compiled flight (``benchmarks/bench_judge.py`` prints the
    ratio): the five oscillation signals share one trend removal and one FFT, and the frequency refinement,
    the harmonic fits, the rate limiter, the load factor and the reductions over the run are compiled
    (:func:`aircraft_models.jit.kernel`; plain Python with ``NUMBA_DISABLE_JIT=1``). The values equal those
    of the numpy formulation they replaced within 1e-9 relative, or 1e-12 of the signal's magnitude for a
    component that small (tests/test_judge_fixture.py, on stored runs).
"""
from __future__ import annotations

import functools
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from aircraft_models.actuators import rate_limit_kernel
from aircraft_models.constants import G_FPS2
from aircraft_models.jit import kernel
from harness.judge.detector import detect_oscillations

__all__ = ["BATCHES", "CHANNEL", "CHATTER_HALF_PERIOD_S", "CHATTER_HYSTERESIS_DEG", "CHATTER_SMOOTH_S", "GustIntensity",
           "INTERNALS", "MIN_WINDOW_S", "OSCILLATION_SIGNALS", "SETTLE_S", "SETTLING_BAND", "SETTLING_FLOOR",
           "STATIC_NAMES", "StepResponse", "WEIGHT_BOUND_FRACTION", "WEIGHT_DRIFT_FRACTION", "WINDOW_S", "air_relative",
           "chatter_time", "final_window", "final_window_metrics", "gust_mean_se", "internals_metrics", "known_metric",
           "normal_load_factor", "rate_limited", "run_metrics", "step_metrics", "step_response"]

#: settling band floor per channel, channel units: about the resolution a pilot or an
#: autopilot holds airspeed (0.5 ft/s, 0.3 kt) and attitude (0.05 deg) to (engineering judgement)
SETTLING_FLOOR = {"U": 0.5, "theta": 0.05}
SETTLING_BAND = 0.05  # fraction of the step
CHANNEL = {"U": ("U_fps", "U_ref_fps", "fps"), "theta": ("theta_deg", "theta_ref_deg", "deg")}
#: signals whose oscillation is measured: (metric stem, logged channel, unit)
OSCILLATION_SIGNALS = (("theta", "theta_deg", "deg"), ("U", "U_fps", "fps"), ("Q", "Q_dps", "dps"),
                       ("elevator_cmd", "elevator_cmd_deg", "deg"), ("nz", "normal load factor", "g"))
WINDOW_S = 10.0      # final window length
SETTLE_S = 10.0      # time allowed after the last command or failure before the window may start
MIN_WINDOW_S = 5.0   # shortest final window judged (two cycles of a 2.5 s oscillation)
BATCHES = 5          # batch means for the standard error of a final-window mean (2 s batches of a 10 s window)
#: chatter: a reversal of the elevator command by more than this (deg, turning points with hysteresis), ...
CHATTER_HYSTERESIS_DEG = 0.1
#: ... within this long of the previous one (a half cycle; 0.5 s is a 1 Hz reversal, faster than the short
#: period of either aircraft, whose half period is about 1 s: the surface hunts rather than flies the aircraft)
CHATTER_HALF_PERIOD_S = 0.5
#: ... of the command averaged over this long: sensor noise (white, to the control rate) averages out, a 3 Hz
#: hunt keeps 83 % of its swing (measured: noisy calm-air runs under 0.5 s of chatter, a hunting one up to 13 s)
CHATTER_SMOOTH_S = 0.1


@dataclass(frozen=True)
class StepResponse:
    """Step-response figures of one commanded step; NaN where the response never got there."""

    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    steady_state_error: float  # |mean error| over the last quarter of the segment, channel units
    interrupted: bool          # the next command came before the run's end
    unsettled_start: bool = False  # the response was outside the band about y0 when the step came


@kernel
def _crossing(t, r, level, start=0):
    """First time from index ``start`` that ``r`` reaches ``level`` (linear interpolation), and its index;
    NaN, -1 if it never does."""
    for i in range(start, len(r)):
        if r[i] >= level:
            if i == 0 or r[i - 1] >= level:
                return float(t[i]), i
            f = (level - r[i - 1]) / (r[i] - r[i - 1])
            return float(t[i - 1] + f * (t[i] - t[i - 1])), i
    return math.nan, -1


@kernel
def _step_kernel(t, y, t_step, t_stop, interrupted, y0, y_final, band):
    """The samples' part of :func:`step_response`: (samples in the segment, t10, t90, settling, max of the
    normalised response (NaN if any is), mean error over the last quarter, the first sample)."""
    n = len(t)
    ts, ys = np.empty(n), np.empty(n)
    m = 0
    for i in range(n):
        if t[i] >= t_step - 1e-9 and (not interrupted or t[i] < t_stop - 1e-9):
            ts[m], ys[m] = t[i], y[i]
            m += 1
    size = y_final - y0
    if m < 2 or size == 0.0:
        return m, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan
    ts, ys = ts[:m], ys[:m]
    r = (ys - y0) / size
    t10, i10 = _crossing(ts, r, 0.1, 0)
    t90 = _crossing(ts, r, 0.9, i10)[0] if i10 >= 0 else math.nan
    k = -1
    for i in range(m):
        if abs(ys[i] - y_final) > band:
            k = i
    if k < 0:
        settling = 0.0
    elif k == m - 1:
        settling = math.nan  # still outside the band when the segment ends
    else:  # last sample outside; interpolate the re-entry
        e0, e1 = abs(ys[k] - y_final), abs(ys[k + 1] - y_final)
        f = (e0 - band) / (e0 - e1) if e0 != e1 else 1.0
        settling = ts[k] + f * (ts[k + 1] - ts[k]) - t_step
    rmax = -math.inf
    for v in r:
        if v != v:
            rmax = math.nan
            break
        rmax = max(rmax, v)
    edge = ts[m - 1] - 0.25 * (ts[m - 1] - ts[0])
    total, count = 0.0, 0
    for i in range(m):
        if ts[i] >= edge:
            total += ys[i] - y_final
            count += 1
    return m, t10, t90, settling, rmax, total / count, ys[0]


def step_response(t: np.ndarray, y: np.ndarray, t_step: float, y0: float, y_final: float, band: float,
                  t_stop: float | None = None, resolution: float = 0.0) -> StepResponse:
    """Rise time (10-90 %), settling time into ``|y - y_final| <= band``, overshoot (% of the step)
    and steady-state error of the response ``y(t)`` to a step from ``y0`` to ``y_final`` at
    ``t_step``, over ``t_step <= t < t_stop`` (default: to the end of ``t``). A peak beyond
    ``y_final`` of at most ``resolution`` (channel units) is no overshoot: on a step a few
    resolutions tall, a percentage of it would grade what the channel cannot resolve."""
    interrupted = bool(t_stop is not None and t_stop < t[-1])
    m, t10, t90, settling, rmax, tail_error, ys0 = _step_kernel(
        np.asarray(t, dtype=float), np.asarray(y, dtype=float), float(t_step),
        float(t_stop) if t_stop is not None else math.inf, interrupted, float(y0), float(y_final), float(band))
    size = y_final - y0
    if m < 2 or size == 0.0:
        return StepResponse(math.nan, math.nan, math.nan, math.nan, interrupted)
    excess = max(0.0, float(rmax) - 1.0)
    overshoot = 100.0 * excess if excess * abs(size) > resolution else 0.0
    return StepResponse(t90 - t10, float(settling), overshoot, abs(float(tail_error)), interrupted,
                        bool(abs(ys0 - y0) > band))


def final_window(t_end: float, t_start: float, events_s: Iterable[float], window_s: float = WINDOW_S,
                 settle_s: float = SETTLE_S, min_window_s: float = MIN_WINDOW_S) -> tuple[float, float] | None:
    """The final window ``(start, end)``: the last ``window_s`` seconds, but starting no earlier
    than ``settle_s`` after the last command or failure; None when that leaves less than
    ``min_window_s`` (a run too short to show whether it settled)."""
    last = max([t_start, *events_s])
    start = max(t_end - window_s, last + settle_s, t_start)
    return (start, t_end) if t_end - start >= min_window_s - 1e-9 else None


@kernel
def _detrended_pp(t, y, i0):
    """Peak to peak of ``y[i0:]`` about its least-squares line in ``t``."""
    n = len(t) - i0
    tm = ym = 0.0
    for i in range(i0, len(t)):
        tm += t[i]
        ym += y[i]
    tm, ym = tm / n, ym / n
    stt = sty = 0.0
    for i in range(i0, len(t)):
        stt += (t[i] - tm) * (t[i] - tm)
        sty += (t[i] - tm) * (y[i] - ym)
    b = sty / stt if stt > 0.0 else 0.0
    lo, hi = math.inf, -math.inf
    for i in range(i0, len(t)):
        r = y[i] - ym - b * (t[i] - tm)
        lo, hi = min(lo, r), max(hi, r)
    return hi - lo


@kernel
def _error_stats(y, ref, i0, batches):
    """(mean, standard error of the mean by ``batches`` batch means, RMS) of ``y - ref`` over ``i0:``."""
    n = len(y) - i0
    total = sq = 0.0
    for i in range(i0, len(y)):
        e = y[i] - ref[i]
        total += e
        sq += e * e
    mean = total / n
    size = n // batches
    se = 0.0
    if size > 0 and batches > 1:
        var = 0.0
        for b in range(batches):
            s = 0.0
            for i in range(i0 + b * size, i0 + (b + 1) * size):
                s += y[i] - ref[i]
            d = s / size - mean
            var += d * d
        se = math.sqrt(var / (batches - 1) / batches)
    return mean, se, math.sqrt(sq / n)


@kernel
def _chatter_kernel(t, x, n, h, half_period):
    """Seconds between consecutive turning points of ``x`` averaged over ``n`` samples (hysteresis ``h``)
    that are closer than ``half_period``: the time spent reversing that fast."""
    direction = 0
    acc = 0.0
    for i in range(n):
        acc += x[i]
    ext, t_ext, last = acc / n, t[n - 1], math.nan
    total = 0.0
    for i in range(n, len(x)):
        acc += x[i] - x[i - n]
        v = acc / n
        if direction == 0:
            if v - ext > h:
                direction, ext, t_ext = 1, v, t[i]
            elif ext - v > h:
                direction, ext, t_ext = -1, v, t[i]
        elif direction * (v - ext) > 0.0:  # further the same way: the extremum moves
            ext, t_ext = v, t[i]
        elif direction * (ext - v) > h:  # reversed by more than h: the extremum was a turning point
            if last == last and t_ext - last < half_period:
                total += t_ext - last
            last = t_ext
            direction, ext, t_ext = -direction, v, t[i]
    return total


def chatter_time(t: np.ndarray, x: np.ndarray, hysteresis: float = CHATTER_HYSTERESIS_DEG,
                 half_period_s: float = CHATTER_HALF_PERIOD_S, smooth_s: float = CHATTER_SMOOTH_S) -> float:
    """Seconds of the run that ``x``, averaged over ``smooth_s``, spends reversing by more than ``hysteresis``
    within ``half_period_s`` of its previous reversal (module docstring)."""
    if len(t) < 2:
        return 0.0
    n = max(1, min(len(t), round(smooth_s / float(t[1] - t[0]))))
    return float(_chatter_kernel(np.asarray(t, dtype=float), np.asarray(x, dtype=float), n, float(hysteresis),
                                 float(half_period_s)))


@dataclass(frozen=True)
class GustIntensity:
    """What judging in continuous turbulence needs of it: the Dryden intensities and the u scale length at
    the trim altitude (:meth:`aircraft_models.wind.Turbulence.parameters`), the airspeed, and the
    bandwidth of the controllers' airspeed loop (rad/s; NDI's ku, Eq. 19)."""

    sigma_u_fps: float
    sigma_w_fps: float
    L_u_ft: float
    airspeed_fps: float
    speed_bandwidth_rad_s: float


@functools.lru_cache(maxsize=256)
def gust_mean_se(sigma: float, L_ft: float, V_fps: float, corner_rad_s: float, T_s: float) -> float:
    """The standard deviation of the ``T_s``-second mean of the airspeed error a Dryden u gust leaves behind
    an airspeed loop of bandwidth ``corner_rad_s``: the loop follows the gust below its bandwidth, so the
    error is the gust high-passed, e = s / (s + corner) u_g, and a window mean weighs its spectrum by
    sinc^2(omega T / 2). Var = int_0^inf Phi_u(omega) omega^2 / (omega^2 + corner^2) sinc^2(omega T / 2)
    d omega, Phi_u the one-sided Dryden PSD (:func:`aircraft_models.wind.dryden_psd`)."""
    from scipy.integrate import quad

    from aircraft_models.wind import dryden_psd

    if sigma <= 0.0 or T_s <= 0.0:
        return 0.0

    def integrand(w: float) -> float:
        x = 0.5 * w * T_s
        sinc2 = (math.sin(x) / x) ** 2 if x > 0 else 1.0
        phi = float(dryden_psd(np.array([w]), sigma, L_ft, V_fps, "u")[0])
        return phi * w * w / (w * w + corner_rad_s ** 2) * sinc2

    top = 200.0 / T_s  # sinc^2 is below 1e-4 of its peak long before
    return math.sqrt(quad(integrand, 0.0, top, limit=400)[0])


def final_window_metrics(t: np.ndarray, c: dict[str, np.ndarray], i0: int,
                         turbulence: GustIntensity | None = None) -> dict[str, float]:
    """The final window's swings, mean and RMS tracking errors and, in turbulence, the gust ratios, over
    the samples ``i0:`` of the (air-relative) channels ``c`` (module docstring)."""
    m: dict[str, float] = {}
    for stem, name, unit in (("theta", "theta_deg", "deg"), ("Q", "Q_dps", "dps"),
                             ("elevator_cmd", "elevator_cmd_deg", "deg")):
        m[f"final_swing_{stem}_{unit}"] = float(_detrended_pp(t, c[name], i0))
    for ch, (y_name, ref_name, unit) in CHANNEL.items():
        mean, se, rms = _error_stats(c[y_name], c[ref_name], i0, BATCHES)
        if ch == "U" and turbulence is not None:
            g = turbulence
            se = max(float(se), gust_mean_se(g.sigma_u_fps, g.L_u_ft, g.airspeed_fps, g.speed_bandwidth_rad_s,
                                             round(float(t[-1] - t[i0]), 6)))
        m[f"mean_error_{ch}_{unit}"], m[f"mean_error_se_{ch}_{unit}"] = float(mean), float(se)
        m[f"tracking_offset_{ch}_{unit}"] = max(0.0, abs(float(mean)) - 3.0 * float(se))
        m[f"rms_error_{ch}_{unit}"] = float(rms)
    if turbulence is not None:
        if turbulence.sigma_w_fps > 0:
            alpha_gust_deg = math.degrees(turbulence.sigma_w_fps / turbulence.airspeed_fps)
            m["gust_rms_theta_ratio_nd"] = m["rms_error_theta_deg"] / alpha_gust_deg
        if turbulence.sigma_u_fps > 0:
            m["gust_rms_U_ratio_nd"] = m["rms_error_U_fps"] / turbulence.sigma_u_fps
    return m


def rate_limited(command: np.ndarray, start: float, rate_per_step: float) -> np.ndarray:
    """Boolean per sample: the rate limiter ahead of the servo (Eq. 40's input) is active, i.e. the
    command moved further than ``rate_per_step`` from the limiter's previous output."""
    out = np.zeros(len(command), dtype=np.bool_)
    _rate_limited_kernel(np.asarray(command, dtype=float), float(start), float(rate_per_step), out)
    return out


@kernel
def _rate_limited_kernel(command, start, step, out):
    prev = start
    for k in range(len(command)):
        d = command[k] - prev
        out[k] = d > step or d < -step
        prev = rate_limit_kernel(prev, command[k], step)  # the plant's own limiter (aircraft_models.actuators)


@kernel
def _gradient_kernel(f, t):
    """``np.gradient(f, t)`` (second-order central differences inside, first-order at the ends), the same
    arithmetic in the same order, in one pass."""
    n = len(f)
    out = np.empty(n)
    h = t[1] - t[0]
    uniform = True
    for i in range(1, n - 1):
        if t[i + 1] - t[i] != h:
            uniform = False
            break
    if uniform:
        for i in range(1, n - 1):
            out[i] = (f[i + 1] - f[i - 1]) / (2.0 * h)
    else:
        for i in range(1, n - 1):
            dx1, dx2 = t[i] - t[i - 1], t[i + 1] - t[i]
            a = -dx2 / (dx1 * (dx1 + dx2))
            b = (dx2 - dx1) / (dx1 * dx2)
            c = dx1 / (dx2 * (dx1 + dx2))
            out[i] = a * f[i - 1] + b * f[i] + c * f[i + 1]
    out[0] = (f[1] - f[0]) / (t[1] - t[0])
    out[n - 1] = (f[n - 1] - f[n - 2]) / (t[n - 1] - t[n - 2])
    return out


@kernel
def _nanminmax(v):
    """``(np.nanmin(v), np.nanmax(v))``; NaN, NaN when every value is NaN."""
    lo, hi = math.inf, -math.inf
    seen = False
    for x in v:
        if x == x:
            seen = True
            if x < lo:
                lo = x
            if x > hi:
                hi = x
    return (lo, hi) if seen else (math.nan, math.nan)


def _minmax(v: np.ndarray) -> tuple[float, float]:
    lo, hi = _nanminmax(np.asarray(v, dtype=float))
    return float(lo), float(hi)


def normal_load_factor(t: np.ndarray, U: np.ndarray, W: np.ndarray, Q_dps: np.ndarray, theta_deg: np.ndarray,
                       g: float) -> np.ndarray:
    """Normal load factor n = -a_z / g, in g, from the body-axis W equation (Eq. 1):
    the specific force along body z is a_z = Wdot - Q U - g cos(theta), so
    n = (Q U + g cos(theta) - Wdot) / g (1 in level flight). Wdot is the central difference of the
    logged W (the plant's Wdot is not logged)."""
    if len(t) < 3:
        return np.full(len(t), math.nan)
    f = [np.asarray(v, dtype=float) for v in (t, U, W, Q_dps, theta_deg)]
    return _load_factor_kernel(*f, float(g))


@kernel
def _load_factor_kernel(t, U, W, Q_dps, theta_deg, g):
    Wdot = _gradient_kernel(W, t)
    out = np.empty(len(t))
    for i in range(len(t)):
        out[i] = (math.radians(Q_dps[i]) * U[i] + g * math.cos(math.radians(theta_deg[i])) - Wdot[i]) / g
    return out


@kernel
def _envelope_kernel(U, W, alpha_trim_deg, have_trim):
    """(peak |alpha - alpha_trim| in deg, minimum airspeed) of the air-relative U, W, NaNs ignored;
    alpha_trim is alpha[0] without ``have_trim``. With U > 0 throughout, alpha = atan2(W, U) rises with
    W / U and the airspeed with U^2 + W^2, so atan2 and hypot are evaluated at the extremes only (the
    same values but for a tie within rounding, where the neighbour's differs by an ulp)."""
    a0 = alpha_trim_deg if have_trim else math.degrees(math.atan2(W[0], U[0]))
    n = len(U)
    lo = hi = q = 0
    r_lo = r_hi = sq_lo = math.nan
    regular = n > 0
    for i in range(n):
        if not (0.0 < U[i] < math.inf and math.isfinite(W[i])):
            regular = False
            break
        ratio, sq = W[i] / U[i], U[i] * U[i] + W[i] * W[i]
        if i == 0 or ratio < r_lo:
            lo, r_lo = i, ratio
        if i == 0 or ratio > r_hi:
            hi, r_hi = i, ratio
        if i == 0 or sq < sq_lo:
            q, sq_lo = i, sq
    if regular:
        peak = max(abs(math.degrees(math.atan2(W[lo], U[lo])) - a0),
                   abs(math.degrees(math.atan2(W[hi], U[hi])) - a0))
        return peak, math.hypot(U[q], W[q])
    peak, vmin = -math.inf, math.inf  # a run that tumbled or diverged: every sample
    seen_a = seen_v = False
    for i in range(n):
        e = abs(math.degrees(math.atan2(W[i], U[i])) - a0)
        if e == e:
            seen_a = True
            peak = max(peak, e)
        v = math.hypot(U[i], W[i])
        if v == v:
            seen_v = True
            vmin = min(vmin, v)
    return (peak if seen_a else math.nan), (vmin if seen_v else math.nan)


def _step_list(result, commands: Sequence, initial_offset) -> list[tuple[str, float, float, float]]:
    """(channel, time, from, to) in channel units: the regulation from a non-zero initial offset,
    then every commanded step, in time order."""
    c = result.channels
    steps = []
    if initial_offset is not None:
        for ch, off in (("U", initial_offset.U_fps), ("theta", initial_offset.theta_deg)):
            if abs(off) > SETTLING_FLOOR[ch]:
                ref0 = float(c[CHANNEL[ch][1]][0])
                steps.append((ch, 0.0, ref0 + off, ref0))
    ref = {ch: None for ch in CHANNEL}
    for cmd in sorted(commands, key=lambda s: s.time_s):
        _, ref_name, _ = CHANNEL[cmd.channel]
        r = c[ref_name]
        before = ref[cmd.channel]
        if before is None:
            before = float(r[0]) if cmd.time_s > 0 else float(r[0]) - cmd.size
        after = before + cmd.size
        ref[cmd.channel] = after
        steps.append((cmd.channel, float(cmd.time_s), before, after))
    return steps


def _worst(values: list[float], interrupted: list[bool]) -> float | None:
    """The largest value; NaN if a step that ran to the end of the run never got there; None when every
    step was cut short by the next command before getting there."""
    kept = [v for v, cut in zip(values, interrupted) if not (cut and math.isnan(v))]
    if not kept:
        return None
    return math.nan if any(math.isnan(v) for v in kept) else max(kept)


def step_metrics(result, commands: Sequence = (), initial_offset=None) -> dict[str, float]:
    """Rise, settling, overshoot and steady-state error per channel and step (module docstring). A step's
    settling and steady-state error are measured until the next command on the same channel (a command
    on the other channel is a disturbance it must ride out) or the end of the run; its shape (rise time,
    overshoot) until the next command on any channel: what the other channel's command does to this one
    (on JSBSim a speed step pitches the c172p by up to a degree) is coupling, graded by the settling and
    the steady-state error, not an overshoot of this step."""
    t, c = result.t, result.channels
    steps = _step_list(result, commands, initial_offset)
    out: dict[str, float] = {}
    for ch, (y_name, _, unit) in CHANNEL.items():
        mine = [s for s in steps if s[0] == ch]
        responses, shapes = [], []
        for k, (_, ts, y0, yf) in enumerate(mine, 1):
            later = [s[1] for s in mine if s[1] > ts + 1e-9]
            any_later = [s[1] for s in steps if s[1] > ts + 1e-9]
            band = max(SETTLING_BAND * abs(yf - y0), SETTLING_FLOOR[ch])
            resp = step_response(t, c[y_name], ts, y0, yf, band, later[0] if later else None, SETTLING_FLOOR[ch])
            responses.append(resp)
            if any_later and (not later or any_later[0] < later[0]):
                shape_resp = step_response(t, c[y_name], ts, y0, yf, band, any_later[0], SETTLING_FLOOR[ch])
            else:
                shape_resp = resp
            if abs(yf - y0) <= SETTLING_FLOOR[ch]:  # a step within the channel's resolution has no shape to grade
                shape_resp = StepResponse(shape_resp.rise_time_s, shape_resp.settling_time_s, shape_resp.overshoot_pct,
                                          shape_resp.steady_state_error, shape_resp.interrupted, True)
            shapes.append(shape_resp)
            if math.isnan(resp.settling_time_s) and not resp.interrupted:
                observed = float(t[-1]) - ts  # watched this long without settling
                out[f"settling_observed_{ch}{f'_step{k}' if len(mine) > 1 else ''}_s"] = observed
                out[f"settling_observed_{ch}_s"] = observed
            if len(mine) > 1:
                shape = {} if shape_resp.unsettled_start else {f"rise_time_{ch}_step{k}_s": shape_resp.rise_time_s,
                                                         f"overshoot_{ch}_step{k}_pct": shape_resp.overshoot_pct}
                out.update({**shape, f"settling_time_{ch}_step{k}_s": resp.settling_time_s,
                            f"steady_state_error_{ch}_step{k}_{unit}": resp.steady_state_error})
        cut = [r.interrupted for r in responses]
        # a step that began before the last one settled has no step shape to grade (rise, overshoot
        # from a y0 the response was not at), only its settling
        shaped = [r for r in shapes if not r.unsettled_start]
        for name, values, excluded in (
                (f"rise_time_{ch}_s", [r.rise_time_s for r in shaped], [r.interrupted for r in shaped]),
                (f"settling_time_{ch}_s", [r.settling_time_s for r in responses], cut),
                (f"overshoot_{ch}_pct", [r.overshoot_pct for r in shaped], [r.interrupted for r in shaped])):
            w = _worst(values, excluded)
            if w is not None:
                out[name] = w
    return out


def air_relative(channels: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The channels with ``U_fps``, ``W_fps`` air-relative when the wind is logged (module docstring)."""
    if "wind_u_fps" not in channels:
        return channels
    out = dict(channels)
    out["U_fps"] = channels["U_fps"] - np.nan_to_num(channels["wind_u_fps"])
    out["W_fps"] = channels["W_fps"] - np.nan_to_num(channels["wind_w_fps"])
    return out


def run_metrics(result, *, commands: Sequence = (), failures: Sequence = (), initial_offset=None,
                actuators=None, trim=None, g_fps2: float = G_FPS2, window_s: float = WINDOW_S,
                settle_s: float = SETTLE_S, gusts: Sequence = (),
                weight_limits: tuple[float, float] | None = None,
                turbulence: GustIntensity | None = None) -> dict[str, float]:
    """Every metric of one run (a :class:`~harness.loop.simulate.RunResult`), physical units.

    ``commands`` and ``failures`` are the scenario's (``time_s``/``after_s``, sizes in ft/s and
    deg); ``actuators`` the aircraft's :class:`~aircraft_models.aircraft.ActuatorData` (limits);
    ``trim`` the plant's trim (alpha_trim); ``gusts`` the atmosphere's discrete gusts (``time_s``,
    ``length_s``: events for the final window like commands and failures); ``weight_limits`` the bias
    corrector's clip (velocity ft/s^2, pitch deg/s^2); ``turbulence`` the continuous turbulence's
    :class:`GustIntensity`. Costs are copied from
    ``result.info`` (Eq. 42, Eq. 13, computed by :func:`harness.run.score`).
    """
    # contiguous copies, once: a compiled loop logs its channels as columns of one array, and every
    # reduction over a strided column costs two to three times as much
    t = np.ascontiguousarray(result.t, dtype=float)
    tel = {k: np.ascontiguousarray(v) for k, v in result.telemetry.items() if k in INTERNALS}
    inertial = {k: np.ascontiguousarray(v) for k, v in result.channels.items()}
    c = air_relative(inertial)
    m: dict[str, float] = {}
    for key, name in (("jperf", "jperf"), ("j_normalised", "j_eq13_normalised"), ("jperf_tracking", "jperf_tracking")):
        if key in result.info:
            m[name] = float(result.info[key])
    if len(t) < 3:
        return m
    m.update(step_metrics(_Channels(result, c), commands, initial_offset))

    # the load factor is an inertial quantity (Eq. 1's W equation on the ground-relative W)
    nz = normal_load_factor(t, inertial["U_fps"], inertial["W_fps"], c["Q_dps"], c["theta_deg"], g_fps2)
    signals = {**c, "normal load factor": nz}
    events = [x.time_s for x in commands] + [f.after_s for f in failures] + [g.time_s + g.length_s for g in gusts]
    window = final_window(float(t[-1]), float(t[0]), events, window_s, settle_s)
    late: dict[str, float] = {}  # metrics added since the results tables' columns were set: after the others
    i0 = None  # the final window's first sample
    if window is None:  # the duration that would leave a final window of the minimum length
        late["duration_for_final_window_s"] = max([float(t[0]), *events]) + settle_s + MIN_WINDOW_S - float(t[0])
    if window is not None and result.status == "ok":
        sel = t >= window[0] - 1e-9
        m["final_window_start_s"] = window[0]
        found = detect_oscillations(t[sel], np.stack([signals[name][sel] for _, name, _ in OSCILLATION_SIGNALS]))
        for (stem, _, unit), osc in zip(OSCILLATION_SIGNALS, found):
            m[f"oscillation_{stem}_pp_{unit}"] = osc.pp
            m[f"oscillation_{stem}_rms_{unit}"] = osc.rms
            m[f"oscillation_{stem}_periodic_pp_{unit}"] = osc.periodic_pp
            m[f"limit_cycle_{stem}_pp_{unit}"] = osc.limit_cycle_pp
            m[f"limit_cycle_{stem}_period_s"] = osc.period_s if osc.sustained else math.nan
        i0 = int(np.argmax(sel))
        late.update(final_window_metrics(t, c, i0, turbulence))
        for ch, (_, _, unit) in CHANNEL.items():
            m[f"steady_state_error_{ch}_{unit}"] = abs(late[f"mean_error_{ch}_{unit}"])

    de, de_cmd = c["elevator_deg"], c["elevator_cmd_deg"]
    rate = np.abs(_gradient_kernel(np.asarray(de, dtype=float), np.asarray(t, dtype=float)))
    m["peak_elevator_rate_dps"] = _minmax(rate)[1]
    if actuators is not None:
        steps = np.diff(t)  # their median, as np.median takes it (the mean of the middle two)
        mid = np.partition(steps, [(len(steps) - 1) // 2, len(steps) // 2])
        dt = float((mid[(len(steps) - 1) // 2] + mid[len(steps) // 2]) / 2)
        limited = rate_limited(de_cmd[:-1], float(de[0]), actuators.elevator_rate_limit_dps * dt * (1 + 1e-9))
        m["elevator_rate_limited_fraction"] = float(limited.mean()) if len(limited) else 0.0
        tol = 0.01  # deg: the plant clamps the surface exactly at its stop
        (m["elevator_position_limited_fraction"], m["elevator_cmd_beyond_travel_fraction"],
         m["thrust_at_ceiling_fraction"], m["thrust_at_zero_fraction"]) = _limit_fractions_kernel(
            de, de_cmd, c["thrust_cmd_lbf"], actuators.elevator_min_deg, actuators.elevator_max_deg, tol,
            actuators.thrust_min_lbf, actuators.thrust_max_lbf)
        if i0 is not None:  # the same tests over the final window
            stop, _, ceiling, zero = _limit_fractions_kernel(
                de[i0:], de_cmd[i0:], c["thrust_cmd_lbf"][i0:], actuators.elevator_min_deg,
                actuators.elevator_max_deg, tol, actuators.thrust_min_lbf, actuators.thrust_max_lbf)
            late["thrust_limited_final_fraction"] = ceiling + zero
            late["elevator_limited_final_fraction"] = stop
    late["elevator_chatter_s"] = chatter_time(t, de_cmd)

    m["peak_abs_Q_dps"] = _minmax(np.abs(c["Q_dps"]))[1]
    peak_alpha, v_min = _envelope_kernel(c["U_fps"], c["W_fps"], math.degrees(trim.alpha) if trim is not None
                                         else 0.0, trim is not None)
    m["peak_alpha_excursion_deg"], m["min_airspeed_fps"] = float(peak_alpha), float(v_min)
    nz_min, nz_max = _minmax(nz)
    m["max_load_factor_g"], m["min_load_factor_g"] = nz_max, nz_min
    m.update(internals_metrics(tel, weight_limits))
    m.update(late)
    return m


@kernel
def _limit_fractions_kernel(de, de_cmd, thrust_cmd, de_min, de_max, tol, thrust_min, thrust_max):
    """Fractions of the samples with the surface on a stop (within ``tol``), its command beyond travel,
    the thrust command at the engine's ceiling and at zero."""
    stop = beyond = ceiling = zero = 0
    for i in range(len(de)):
        stop += de[i] >= de_max - tol or de[i] <= de_min + tol
        beyond += de_cmd[i] > de_max or de_cmd[i] < de_min
    for i in range(len(thrust_cmd)):
        ceiling += thrust_cmd[i] >= thrust_max
        zero += thrust_cmd[i] <= thrust_min
    return stop / len(de), beyond / len(de_cmd), ceiling / len(thrust_cmd), zero / len(thrust_cmd)


class _Channels:
    """A run's time and (air-relative) channels, as :func:`step_metrics` reads them."""

    def __init__(self, result, channels: dict[str, np.ndarray]) -> None:
        self.t, self.channels = result.t, channels


#: the telemetry :func:`internals_metrics` reads
INTERNALS = ("gain_rejections", "ku", "kq", "ktheta", "abc_w_velocity", "abc_w_pitch")
#: a weight within this fraction of the corrector's clip is held by the clip, not by sigma-modification
WEIGHT_BOUND_FRACTION = 0.9
#: drift: the weight's mean over the last quarter of the run moved from that over the quarter before by
#: more than this fraction of the clip (weights following gusts move about a mean; a drift walks away)
WEIGHT_DRIFT_FRACTION = 0.1


def internals_metrics(tel: dict[str, np.ndarray], weight_limits: tuple[float, float] | None = None
                      ) -> dict[str, float]:
    """SNAC-NDI's gain ranges and rejections; the bias corrector's weight ranges and whether they
    stayed bounded: finite, below :data:`WEIGHT_BOUND_FRACTION` of the corrector's own clip
    (``weight_limits``, velocity ft/s^2 and pitch deg/s^2), and not drifting (the last quarter's mean
    within :data:`WEIGHT_DRIFT_FRACTION` of the clip of the third quarter's). Weights that move with
    gusts or sensor noise about a steady mean are bounded; constancy is not asked. Without the limits
    (an old caller) the older test applies: no larger in the last quarter than before it, 5 % slack."""
    m: dict[str, float] = {}
    if "gain_rejections" in tel:
        for k in ("ku", "kq", "ktheta"):
            v = tel[k]
            m[f"gain_{k}_min_nd"], m[f"gain_{k}_max_nd"] = _minmax(v)
        m["gain_rejections_count"] = float(tel["gain_rejections"][-1])
    bounded = []
    for i, (name, unit) in enumerate((("abc_w_velocity", "fps2"), ("abc_w_pitch", "dps2"))):
        if name not in tel:
            continue
        w = tel[name]
        m[f"{name}_min_{unit}"], m[f"{name}_max_{unit}"] = _minmax(w)
        n = len(w)
        finite = bool(np.all(np.isfinite(w)))
        if weight_limits is not None:
            lim = float(weight_limits[i])
            q3, q4 = w[n // 2: 3 * n // 4], w[3 * n // 4:]
            drift = abs(float(np.mean(q4)) - float(np.mean(q3))) if len(q3) and len(q4) else 0.0
            m[f"{name}_drift_{unit}"] = drift
            bounded.append(finite and float(np.max(np.abs(w))) < WEIGHT_BOUND_FRACTION * lim
                           and drift <= WEIGHT_DRIFT_FRACTION * lim)
            continue
        early, late = np.abs(w[: 3 * n // 4]), np.abs(w[3 * n // 4:])
        peak_early = float(early.max()) if len(early) else 0.0
        bounded.append(finite and (len(late) == 0 or float(late.max()) <= 1.05 * peak_early + 1e-9))
    if bounded:
        m["abc_weights_bounded_bool"] = float(all(bounded))
    return m


_STEP_NAME = re.compile(r"^((rise_time|settling_time|settling_observed)_(U|theta)(_step\d+)?_s"
                        r"|overshoot_(U|theta)(_step\d+)?_pct"
                        r"|steady_state_error_(U(_step\d+)?_fps|theta(_step\d+)?_deg))$")


def known_metric(name: str) -> bool:
    """Whether ``name`` is a metric :func:`run_metrics` can produce (for validating criteria)."""
    if _STEP_NAME.match(name):
        return True
    return name in STATIC_NAMES


STATIC_NAMES = frozenset(
    ["jperf", "j_eq13_normalised", "jperf_tracking", "final_window_start_s", "duration_for_final_window_s",
     "peak_elevator_rate_dps",
     "elevator_rate_limited_fraction", "elevator_position_limited_fraction", "elevator_cmd_beyond_travel_fraction",
     "thrust_at_ceiling_fraction", "thrust_at_zero_fraction", "thrust_limited_final_fraction",
     "elevator_limited_final_fraction", "elevator_chatter_s", "gust_rms_theta_ratio_nd", "gust_rms_U_ratio_nd",
     "final_swing_theta_deg", "final_swing_Q_dps", "final_swing_elevator_cmd_deg", "peak_abs_Q_dps",
     "peak_alpha_excursion_deg",
     "min_airspeed_fps", "max_load_factor_g", "min_load_factor_g", "gain_rejections_count",
     "abc_weights_bounded_bool"]
    # stability margins of the linearised loop (harness.analysis.MARGIN_METRICS)
    + ["margin_elevator_gain_db", "margin_elevator_phase_deg", "margin_elevator_delay_s", "margin_throttle_gain_db",
       "margin_throttle_phase_deg"]
    # handling qualities of the linearised pitch-attitude response (harness.analysis.HANDLING_METRICS)
    + ["handling_level_nd", "handling_short_period_wn_rad_s", "handling_short_period_zeta_nd", "handling_cap_nd",
       "handling_bandwidth_rad_s", "handling_phase_delay_s"]
    + [f"gain_{k}_{e}_nd" for k in ("ku", "kq", "ktheta") for e in ("min", "max")]
    + [f"abc_w_{w}_{e}_{u}" for w, u in (("velocity", "fps2"), ("pitch", "dps2")) for e in ("min", "max", "drift")]
    + [f"{kind}_{stem}_{q}_{unit}" for stem, _, unit in OSCILLATION_SIGNALS
       for kind, q in (("oscillation", "pp"), ("oscillation", "rms"), ("oscillation", "periodic_pp"),
                       ("limit_cycle", "pp"))]
    + [f"limit_cycle_{stem}_period_s" for stem, _, _ in OSCILLATION_SIGNALS]
    + [f"{kind}_{ch}_{unit}" for ch, (_, _, unit) in CHANNEL.items()
       for kind in ("mean_error", "mean_error_se", "tracking_offset", "rms_error")])
