"""Handling-quality figures of the closed loop from its pitch-attitude response, with their Levels.

What each figure reads (``response`` below is a python-control LTI, a
:class:`~control.FrequencyResponseData` or a :class:`~harness.analysis.sweep.FrequencyResponse`):

- **Short-period frequency and damping, by a lower-order equivalent system** (MIL-STD-1797A, 4.2.1.1 and
  its appendix on equivalent systems): :func:`loes_fit` fits

  .. math::

      \\frac{\\theta}{F}(s) = \\frac{K (s + 1/T_{\\theta_2}) e^{-\\tau s}}{s^m (s^2 + 2 \\zeta_{sp}
      \\omega_{sp} s + \\omega_{sp}^2)}

  over 0.1-10 rad/s, minimising 1797A's mismatch
  :math:`J = \\frac{20}{n} \\sum (\\Delta G^2 + 0.01745 \\Delta \\Phi^2)` (gain dB, phase deg) with
  :func:`scipy.optimize.least_squares`. ``m = 1`` is 1797A's theta/Fes (a stick-force input, a
  rate-like response); the controllers here are attitude-command (the pilot's input is theta_cmd and
  theta/theta_cmd -> 1 at low frequency), so :func:`handling_qualities` fits theta/theta_cmd with
  ``m = 0``. 1/T_theta2 is free unless fixed (1797A allows fixing it at the airframe's value).
- **CAP** = omega_sp^2 / (n/alpha), n/alpha = V / (g T_theta2) (g/rad, V the true airspeed). An
  inversion controller cancels the airframe's zero in theta/theta_cmd, so the LOES zero is not the
  airframe's; :func:`handling_qualities` therefore takes T_theta2 from the flight path's response to
  attitude, gamma/theta = 1 / (T_theta2 s + 1) (:func:`flight_path_lag`, fitted to the same sweep), and
  from the LOES zero only when no flight-path response is given.
- **Bandwidth and phase delay** (MIL-STD-1797A 4.2.1.2, read as follows): on theta/theta_cmd,
  omega_180 is the lowest frequency where the phase (unwrapped from low frequency) reaches -180 deg;
  the phase bandwidth the lowest where it reaches -135 deg (45 deg of phase margin for a pure-gain pilot);
  the gain bandwidth the frequency below omega_180 where the gain is 6 dB above the gain at omega_180
  (6 dB of gain margin); the bandwidth the lower of the two (the phase bandwidth alone when the gain
  one does not exist); the phase delay
  tau_p = -(Phi(2 omega_180) + 180 deg) / (57.3 * 2 omega_180).

Levels: :data:`DAMPING_LIMITS` (MIL-F-8785C 3.2.2.1.2), :data:`CAP_LIMITS` (MIL-F-8785C 3.2.2.1.1,
Figures 1-3), :data:`BANDWIDTH_LIMITS` (MIL-STD-1797A 4.2.1.2). The flight phase: the paper's cases are
cruise of the c182 (and the c172p on JSBSim), MIL-F-8785C 1.5's **Category B** (climb, cruise, loiter:
gradual manoeuvres without precision tracking), applied to damping and CAP. 1797A publishes bandwidth
boundaries for Categories A and C only; for Category B :func:`levels` applies Category C's (the
terminal-phase boundaries of light airplanes: Category A's are calibrated on fighters in precision
tracking and air combat, a task the paper's aircraft do not fly). Level 4 means worse than Level 3
(outside every boundary). The overall Level is the worst.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import control
import numpy as np
from scipy import optimize

from aircraft_models.constants import G_FPS2

__all__ = ["BANDWIDTH_LIMITS", "CAP_LIMITS", "DAMPING_LIMITS", "Bandwidth", "HandlingQualities", "LoesFit",
           "WN_MIN", "attitude_bandwidth", "flight_path_lag", "handling_qualities", "level_of", "levels",
           "loes_fit", "loes_response"]

#: MIL-F-8785C 3.2.2.1.2 (Table IV), short-period damping ratio: (min, max) for Levels 1, 2, 3, per Category
DAMPING_LIMITS = {
    "A": ((0.35, 1.30), (0.25, 2.00), (0.15, math.inf)),
    "B": ((0.30, 2.00), (0.20, 2.00), (0.15, math.inf)),
    "C": ((0.35, 1.30), (0.25, 2.00), (0.15, math.inf)),
}
#: MIL-F-8785C 3.2.2.1.1 (Figures 1-3, Class I), CAP (g^-1 s^-2): (min, max) for Levels 1 and 2 per
#: Category; the Figures draw no Level 3 boundary in CAP, so outside Level 2 is Level 3
CAP_LIMITS = {
    "A": ((0.28, 3.6), (0.16, 10.0)),
    "B": ((0.085, 3.6), (0.038, 10.0)),
    "C": ((0.16, 3.6), (0.096, 10.0)),
}
#: the same Figures' floor on omega_sp (rad/s) for Levels 1 and 2 (Category B has none), part of the CAP Level
WN_MIN = {"A": (1.0, 0.6), "B": (0.0, 0.0), "C": (0.87, 0.6)}
#: MIL-STD-1797A 4.2.1.2 (the pitch-attitude bandwidth / phase delay figure): per Category, Levels 1, 2, 3 as
#: (minimum bandwidth rad/s, maximum phase delay s); Category B has no published boundary (module
#: docstring: Category C's apply). Read as the boundaries are commonly quoted from the figure (Level 1
#: corner 2.5 rad/s / 0.12 s for Category C, 6.5 rad/s / 0.12 s for A); not yet checked against a copy of
#: the standard
BANDWIDTH_LIMITS = {
    "A": ((6.5, 0.12), (4.0, 0.20), (0.0, 0.25)),
    "C": ((2.5, 0.12), (1.5, 0.17), (0.0, 0.25)),
}
BANDWIDTH_LIMITS["B"] = BANDWIDTH_LIMITS["C"]

#: 1797A's weight on the phase mismatch (deg^2) against the gain mismatch (dB^2)
PHASE_WEIGHT = 0.01745
FIT_BAND = (0.1, 10.0)


# --------------------------------------------------------------------------------------------- data

def _samples(response, omega: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(omega, H) of ``response``: an FRD's or FrequencyResponse's own points, or an LTI evaluated on
    ``omega`` (default 4000 points over 1e-3-1e3 rad/s)."""
    if isinstance(response, control.FrequencyResponseData):
        return np.asarray(response.omega, float), np.asarray(response.frdata[0, 0, :], complex)
    if hasattr(response, "omega_rad_s") and hasattr(response, "response"):
        return np.asarray(response.omega_rad_s, float), np.asarray(response.response, complex)
    if isinstance(response, control.LTI):
        w = np.geomspace(1e-3, 1e3, 4000) if omega is None else np.asarray(omega, float)
        return w, np.asarray(response(1j * w), complex).reshape(-1)
    raise TypeError(f"a frequency response or LTI system, not {type(response).__name__}")


class _Interpolated:
    """Gain (dB) and phase (deg, unwrapped from the lowest frequency) between the points, linear in
    log omega; NaN outside them."""

    def __init__(self, omega: np.ndarray, H: np.ndarray, sign: float = 1.0) -> None:
        order = np.argsort(omega)
        self.w, H = omega[order], sign * H[order]
        self.lw = np.log(self.w)
        self.db = 20 * np.log10(np.abs(H))
        self.ph = np.degrees(np.unwrap(np.angle(H)))

    def at(self, w: float) -> tuple[float, float]:
        if not (self.w[0] <= w <= self.w[-1]):
            return math.nan, math.nan
        lw = math.log(w)
        return float(np.interp(lw, self.lw, self.db)), float(np.interp(lw, self.lw, self.ph))

    def first_crossing(self, values: np.ndarray, level: float, lo: int = 0, hi: int | None = None,
                       downward_from: bool = False) -> float:
        """The frequency of the first crossing of ``level`` by ``values`` (scanning up from ``lo``, or down
        from ``hi`` with ``downward_from``), interpolated in log omega; NaN if none."""
        hi = len(values) - 1 if hi is None else hi
        idx = range(hi - 1, lo - 1, -1) if downward_from else range(lo, hi)
        for i in idx:
            a, b = values[i] - level, values[i + 1] - level
            if a == 0:
                return float(self.w[i])
            if a * b < 0:
                f = a / (a - b)
                return float(math.exp(self.lw[i] + f * (self.lw[i + 1] - self.lw[i])))
        return math.nan


# --------------------------------------------------------------------------------------------- LOES

@dataclass(frozen=True)
class LoesFit:
    """A lower-order equivalent system (module docstring): gain K, zero 1/T_theta2 (1/s), short-period
    damping and natural frequency (rad/s), equivalent delay tau (s), ``integrator`` m, 1797A's mismatch
    ``cost`` and the fit's frequencies."""

    gain: float
    inv_t_theta2: float
    zeta: float
    wn_rad_s: float
    tau_s: float
    integrator: int
    cost: float
    omega_rad_s: np.ndarray = field(repr=False)

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        """The fitted response at ``omega`` (rad/s)."""
        return loes_response(np.asarray(omega, float), self.gain, self.inv_t_theta2, self.zeta, self.wn_rad_s,
                     self.tau_s, self.integrator)

    def tf(self, pade_order: int = 0) -> control.TransferFunction:
        """The fit as a transfer function, its delay a Pade approximation of ``pade_order`` (0: none)."""
        s = control.tf("s")
        g = self.gain * (s + self.inv_t_theta2) / (s ** self.integrator * (s ** 2 + 2 * self.zeta * self.wn_rad_s * s
                                                                           + self.wn_rad_s ** 2))
        if pade_order and self.tau_s > 0:
            g = g * control.tf(*control.pade(self.tau_s, pade_order))
        return g


def loes_response(w, K, z, zeta, wn, tau, m):
    """The LOES (module docstring) at ``w`` (rad/s): gain ``K``, zero ``z`` = 1/T_theta2 (1/s), damping
    ``zeta``, frequency ``wn`` (rad/s), delay ``tau`` (s), ``m`` free integrators."""
    s = 1j * w
    return K * (s + z) * np.exp(-tau * s) / (s ** m * (s * s + 2 * zeta * wn * s + wn * wn))


def loes_fit(response, omega_range: tuple[float, float] = FIT_BAND, integrator: int = 1,
             inv_t_theta2: float | None = None, n_points: int = 40) -> LoesFit:
    """Fit MIL-STD-1797A's pitch LOES (module docstring) to ``response`` over ``omega_range``.

    Parameters
    ----------
    response : an LTI (evaluated at ``n_points`` log-spaced frequencies), an FRD or a FrequencyResponse
        (its own points inside the range)
    omega_range : the fit's band, rad/s (1797A: 0.1-10)
    integrator : m, the free integrators of the form (1: theta/Fes; 0: an attitude-command theta/theta_cmd)
    inv_t_theta2 : fix the zero 1/T_theta2 (1/s); None fits it
    n_points : the LTI's frequencies

    Returns
    -------
    the :class:`LoesFit`, from the best of a grid of starts
    """
    lo, hi = omega_range
    w, H = _samples(response, np.geomspace(lo, hi, n_points))
    keep = (w >= lo * (1 - 1e-9)) & (w <= hi * (1 + 1e-9)) & np.isfinite(H)
    w, H = w[keep], H[keep]
    if len(w) < 6:
        raise ValueError(f"{len(w)} frequencies in {lo}-{hi} rad/s: too few to fit")
    n = len(w)
    scale = math.sqrt(20.0 / n)
    fixed_z = inv_t_theta2 is not None

    def unpack(p):
        k = 0
        lK = p[k]; k += 1  # noqa: E702
        z = inv_t_theta2 if fixed_z else math.exp(p[k])
        k += 0 if fixed_z else 1
        return math.exp(lK), z, p[k], math.exp(p[k + 1]), p[k + 2]

    best = None
    # the gain's sign from the lowest frequency, below the modes: there the form is K z / wn^2 / (jw)^m
    lowest = int(np.argmin(w))
    for sign in ((1.0,) if np.real(H[lowest] * (1j * w[lowest]) ** integrator) >= 0 else (-1.0,)):
        for wn0 in (0.5, 1.5, 4.0):
            for zeta0 in (0.3, 0.8, 2.0):
                for z0 in ((None,) if fixed_z else (0.5, 2.0, 8.0)):
                    zz = inv_t_theta2 if fixed_z else z0
                    shape = loes_response(w, 1.0, zz, zeta0, wn0, 0.0, integrator)
                    lK0 = float(np.mean(np.log(np.abs(H) / np.abs(shape))))
                    p0 = [lK0] + ([] if fixed_z else [math.log(z0)]) + [zeta0, math.log(wn0), 0.02]
                    lb = [-50.0] + ([] if fixed_z else [math.log(1e-3)]) + [0.01, math.log(0.05), 0.0]
                    ub = [50.0] + ([] if fixed_z else [math.log(1e3)]) + [10.0, math.log(100.0), 0.5]

                    def residuals(p, sign=sign):
                        K, z, zeta, wn, tau = unpack(p)
                        ratio = sign * loes_response(w, K, z, zeta, wn, tau, integrator) / H
                        return scale * np.concatenate([20 * np.log10(np.abs(ratio)),
                                                       math.sqrt(PHASE_WEIGHT) * np.degrees(np.angle(ratio))])

                    try:
                        sol = optimize.least_squares(residuals, p0, bounds=(lb, ub), x_scale="jac")
                    except ValueError:
                        continue
                    cost = float(np.sum(sol.fun ** 2))
                    if best is None or cost < best[0]:
                        best = (cost, sign, sol.x)
    assert best is not None
    cost, sign, p = best
    K, z, zeta, wn, tau = unpack(p)
    return LoesFit(sign * K, z, float(zeta), wn, float(tau), integrator, cost, w)


def flight_path_lag(response, omega_range: tuple[float, float] = FIT_BAND) -> float:
    """T_theta2 (s) of the flight path's response to pitch attitude, gamma/theta = 1 / (T_theta2 s + 1),
    fitted (complex least squares, relative) over ``omega_range``."""
    lo, hi = omega_range
    w, H = _samples(response, np.geomspace(lo, hi, 40))
    keep = (w >= lo) & (w <= hi) & np.isfinite(H)
    w, H = w[keep], H[keep]

    def residuals(p):
        r = (1.0 / (1j * w * math.exp(p[0]) + 1)) / H - 1
        return np.concatenate([r.real, r.imag])

    sol = optimize.least_squares(residuals, [0.0])
    return float(math.exp(sol.x[0]))


# --------------------------------------------------------------------------------------------- bandwidth

@dataclass(frozen=True)
class Bandwidth:
    """MIL-STD-1797A 4.2.1.2's figures of a pitch-attitude response (module docstring), rad/s and s."""

    bandwidth_rad_s: float
    gain_bandwidth_rad_s: float
    phase_bandwidth_rad_s: float
    omega_180_rad_s: float
    phase_delay_s: float


def attitude_bandwidth(response, sign: float = 1.0) -> Bandwidth:
    """The attitude bandwidth and phase delay of ``response`` (theta/theta_cmd, or ``sign = -1`` for a
    negative-gain response such as theta/elevator), module docstring. An LTI is evaluated on 4000 points
    over 1e-3-1e3 rad/s; measured responses are interpolated between their points (linear in log omega),
    and a figure whose frequency falls outside them is NaN."""
    w, H = _samples(response)
    f = _Interpolated(w, H, sign)
    w180 = f.first_crossing(f.ph, -180.0)
    w135 = f.first_crossing(f.ph, -135.0)
    wgain = math.nan
    tau_p = math.nan
    if math.isfinite(w180):
        g180, _ = f.at(w180)
        i180 = int(np.searchsorted(f.w, w180))
        wgain = f.first_crossing(f.db, g180 + 6.0, hi=min(i180, len(f.w) - 1), downward_from=True)
        _, ph2 = f.at(2 * w180)
        tau_p = -math.radians(ph2 + 180.0) / (2 * w180)  # 1797A writes the degrees-per-radian as 57.3
    bw = min(wgain, w135) if math.isfinite(wgain) else w135
    return Bandwidth(bw, wgain, w135, w180, tau_p)


# --------------------------------------------------------------------------------------------- levels

def level_of(value: float, bounds) -> int:
    """The first Level (1, 2, 3...) whose (min, max) holds ``value``; one past the last if none (NaN: 0,
    undetermined)."""
    if not math.isfinite(value):
        return 0
    for i, (a, b) in enumerate(bounds, start=1):
        if a <= value <= b:
            return i
    return len(bounds) + 1


def levels(zeta: float, wn: float, cap: float, bandwidth: float, phase_delay: float,
           category: str = "B") -> dict[str, int]:
    """The Level of each figure for flight-phase ``category`` (module docstring), and ``overall``, the worst
    (0 where a figure is undetermined; the overall Level then is the worst of the others)."""
    out = {"short_period_zeta": level_of(zeta, DAMPING_LIMITS[category])}
    lc = level_of(cap, CAP_LIMITS[category])
    if lc:
        floors = WN_MIN[category]
        floor = next((i for i, m in enumerate(floors, start=1) if wn >= m), len(floors) + 1)
        lc = max(lc, floor)
    out["cap"] = lc
    b = BANDWIDTH_LIMITS[category]
    out["bandwidth"] = level_of(bandwidth, [(lim[0], math.inf) for lim in b])
    out["phase_delay"] = level_of(phase_delay, [(-math.inf, lim[1]) for lim in b])
    known = [v for v in out.values() if v]
    out["overall"] = max(known) if known else 0
    return out


@dataclass(frozen=True)
class HandlingQualities:
    """The handling-quality figures of a pitch-attitude response with their Levels (module docstring)."""

    short_period_wn_rad_s: float
    short_period_zeta: float
    cap: float
    bandwidth_rad_s: float
    phase_delay_s: float
    level: int
    levels: dict
    category: str
    n_alpha_g_per_rad: float
    t_theta2_s: float
    t_theta2_source: str
    loes: LoesFit
    bandwidths: Bandwidth

    def as_dict(self) -> dict:
        """The figures of ``summary.json`` (issue 21), the per-figure Levels and what they rest on."""
        return {"short_period_wn_rad_s": self.short_period_wn_rad_s, "short_period_zeta": self.short_period_zeta,
                "cap": self.cap, "bandwidth_rad_s": self.bandwidth_rad_s, "phase_delay_s": self.phase_delay_s,
                "level": self.level, "levels": dict(self.levels), "category": self.category,
                "n_alpha_g_per_rad": self.n_alpha_g_per_rad, "t_theta2_s": self.t_theta2_s,
                "t_theta2_source": self.t_theta2_source, "loes_cost": self.loes.cost, "loes_tau_s": self.loes.tau_s,
                "loes_inv_t_theta2": self.loes.inv_t_theta2, "bandwidth": asdict(self.bandwidths)}


def handling_qualities(theta_cmd, airspeed_fps: float, g_fps2: float = G_FPS2, flight_path=None,
                       category: str = "B", integrator: int = 0,
                       omega_range: tuple[float, float] = FIT_BAND) -> HandlingQualities:
    """The handling-quality figures of a closed loop from its pitch-attitude response.

    Parameters
    ----------
    theta_cmd : theta/theta_cmd (LTI, FRD or FrequencyResponse): the LOES fit (``integrator`` m = 0, an
        attitude-command response) and the bandwidth and phase delay are taken from it
    airspeed_fps, g_fps2 : the true airspeed (ft/s) and gravity (ft/s^2) of n/alpha = V / (g T_theta2)
    flight_path : gamma/theta, for T_theta2 (:func:`flight_path_lag`); None takes it from the LOES zero
    category : the flight phase, "A", "B" or "C" (module docstring: B for the paper's cruise)
    omega_range : the LOES fit's band, rad/s

    Returns
    -------
    the :class:`HandlingQualities`
    """
    fit = loes_fit(theta_cmd, omega_range, integrator=integrator)
    if flight_path is not None:
        t2, source = flight_path_lag(flight_path, omega_range), "flight_path"
    else:
        t2, source = 1.0 / fit.inv_t_theta2, "loes"
    n_alpha = airspeed_fps / (g_fps2 * t2)
    cap = fit.wn_rad_s ** 2 / n_alpha
    bw = attitude_bandwidth(theta_cmd)
    lv = levels(fit.zeta, fit.wn_rad_s, cap, bw.bandwidth_rad_s, bw.phase_delay_s, category)
    return HandlingQualities(fit.wn_rad_s, fit.zeta, cap, bw.bandwidth_rad_s, bw.phase_delay_s, lv["overall"], lv,
                             category, n_alpha, t2, source, fit, bw)
