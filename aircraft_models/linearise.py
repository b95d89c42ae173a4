"""Open-loop linear modes: the short-period and phugoid of a plant linearised about level-flight trim.

The analytic model is linearised numerically: the 4-state Jacobian of Eqs. 1-2
(:class:`~aircraft_models.longitudinal.LongitudinalDynamics`, state U, W, Q, theta) by central
differences about :func:`~aircraft_models.trim.trim_level_flight`, elevator and thrust held at
their trim values. JSBSim is linearised by its own ``FGLinearization`` about its full trim; the
longitudinal block (Vt, alpha, theta, q) is kept, with engine rpm, the lateral states and
altitude held, so both plants answer the same question: the rigid-body longitudinal modes with
the controls fixed.

The two modes are read off the four eigenvalues: the pair of largest magnitude is the short
period, the other the phugoid. A pair (l1, l2), complex or real, is reported as the
second-order system it is: natural frequency ``sqrt(l1 l2)`` and damping ratio
``-(l1 + l2) / (2 wn)`` (above 1 when the pair is real).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .aircraft import AircraftData
from .longitudinal import LongitudinalDynamics, engine_thrust_kernel
from .trim import TrimPoint, trim_level_flight

__all__ = ["LinearModes", "Mode", "analytic_jacobian", "analytic_modes", "fit_phugoid", "jsbsim_modes",
           "jsbsim_phugoid", "modes_of"]

#: relative step of the central differences (per state, scaled by a typical size of the state)
_FD_SCALE = np.array([1.0, 1.0, 0.01, 0.01])  # ft/s, ft/s, rad/s, rad
_FD_STEP = 1e-4


@dataclass(frozen=True)
class Mode:
    """A second-order mode: its eigenvalue pair, natural frequency (rad/s) and damping ratio."""

    name: str
    eigenvalues: tuple[complex, complex]
    wn_rad_s: float
    zeta: float

    @property
    def period_s(self) -> float:
        """Damped period, s (inf for a real pair)."""
        wd = self.wn_rad_s * math.sqrt(max(0.0, 1.0 - self.zeta ** 2))
        return 2.0 * math.pi / wd if wd > 0 else math.inf


@dataclass(frozen=True)
class LinearModes:
    """A plant's trim and longitudinal modes at one flight condition."""

    plant: str
    airspeed_fps: float
    altitude_ft: float
    trim: TrimPoint
    A: np.ndarray  # 4x4 state matrix, in the plant's own state order
    state_names: tuple[str, ...]
    short_period: Mode
    phugoid: Mode


def _mode(name: str, pair: np.ndarray) -> Mode:
    l1, l2 = complex(pair[0]), complex(pair[1])
    prod = (l1 * l2).real
    wn = math.sqrt(abs(prod))
    zeta = -(l1 + l2).real / (2.0 * wn) if wn > 0 else math.nan
    return Mode(name, (l1, l2), wn, zeta)


def modes_of(A: np.ndarray) -> tuple[Mode, Mode]:
    """(short period, phugoid) from a 4x4 longitudinal state matrix."""
    eig = np.linalg.eigvals(np.asarray(A, dtype=float))
    if eig.shape != (4,):
        raise ValueError(f"need a 4x4 state matrix, got shape {np.shape(A)}")
    eig = eig[np.argsort(-np.abs(eig))]
    return _mode("short period", eig[:2]), _mode("phugoid", eig[2:])


def analytic_jacobian(aircraft: AircraftData, trim: TrimPoint) -> np.ndarray:
    """d(Udot, Wdot, Qdot, thetadot)/d(U, W, Q, theta) of Eqs. 1-2 at ``trim``, controls and the engine's
    state held: the thrust follows the airspeed by the steady thrust's slope at a held throttle (``T_U``, 0 in
    the paper's model), the slope FGLinearization's steady engine gives JSBSim's thrust."""
    dyn = LongitudinalDynamics(aircraft, trim.altitude_ft, trim.state.U)
    x0 = np.array(trim.state, dtype=float)
    de, T0 = trim.controls

    def derivatives(x: np.ndarray) -> np.ndarray:
        T = engine_thrust_kernel(dyn.p, T0, x[0])
        return np.array(dyn.derivatives(x[0], x[1], x[2], x[3], de, T))

    A = np.empty((4, 4))
    for j in range(4):
        h = _FD_STEP * _FD_SCALE[j] * max(1.0, abs(x0[j]))
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        A[:, j] = (derivatives(xp) - derivatives(xm)) / (2.0 * h)
    return A


def analytic_modes(aircraft: AircraftData, airspeed_fps: float, altitude_ft: float) -> LinearModes:
    """Trim and modes of the analytic model; raises TrimError where it cannot trim."""
    trim = trim_level_flight(aircraft, airspeed_fps, altitude_ft)
    A = analytic_jacobian(aircraft, trim)
    sp, ph = modes_of(A)
    return LinearModes("analytic", airspeed_fps, altitude_ft, trim, A, ("U", "W", "Q", "theta"), sp, ph)


def jsbsim_modes(model: str, airspeed_fps: float, altitude_ft: float) -> LinearModes:
    """Trim and modes of JSBSim's ``model`` from its own linearisation (FGLinearization) about its
    full trim; raises TrimError or PlantError as the JSBSim plant does."""
    import jsbsim

    from .jsbsim.plant import JSBSimPlant

    plant = JSBSimPlant(model)
    try:
        fdm = plant.trimmed_fdm(airspeed_fps, altitude_ft)
        trim = plant.trim_point(fdm, altitude_ft)
        lin = jsbsim.FGLinearization(fdm)
        names = tuple(lin.x_names)
        keep = [names.index(n) for n in ("Vt", "Alpha", "Theta", "Q")]
        A = np.asarray(lin.system_matrix, dtype=float)[np.ix_(keep, keep)]
    finally:
        plant.close()
    sp, ph = modes_of(A)
    return LinearModes("jsbsim", airspeed_fps, altitude_ft, trim, A, ("Vt", "alpha", "theta", "q"), sp, ph)


#: JSBSim's free phugoid (:func:`jsbsim_phugoid`): an elevator pulse (normalised command, s), the response
#: flown (s) and the part fitted (from this time on, the short period gone)
PULSE_NORM, PULSE_S, RESPONSE_S, FIT_FROM_S = 0.05, 1.0, 120.0, 10.0
#: the interval of the airspeed samples fitted (s): a phugoid's period is 15-40 s, so 10 Hz keeps 150 or more
#: samples a period, and the fit (9 starts of a least-squares search) costs a twelfth of fitting every FDM step
FIT_DT_S = 0.1


def fit_phugoid(t: np.ndarray, V: np.ndarray) -> tuple[Mode, float]:
    """The damped oscillation ``A exp(-zeta wn t) cos(wd t + phase) + c`` fitted to an airspeed history
    (least squares): the mode, and the fit's rms residual (ft/s)."""
    from scipy.optimize import least_squares

    t = np.asarray(t, float) - t[0]
    V = np.asarray(V, float)

    def residual(q: np.ndarray) -> np.ndarray:
        A, zeta, wn, phase, c = q
        wd = wn * math.sqrt(max(1e-12, 1.0 - zeta * zeta))
        return A * np.exp(-zeta * wn * t) * np.cos(wd * t + phase) + c - V

    best = None
    for wn0 in (0.15, 0.25, 0.35):
        for ph0 in (0.0, 1.5, 3.0):
            sol = least_squares(residual, [np.ptp(V) / 2, 0.1, wn0, ph0, float(V.mean())],
                                bounds=([-np.inf, -0.5, 0.02, -10.0, -np.inf], [np.inf, 0.95, 2.0, 10.0, np.inf]))
            if best is None or sol.cost < best.cost:
                best = sol
    A, zeta, wn, _, _ = best.x
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    pair = (complex(-zeta * wn, wd), complex(-zeta * wn, -wd))
    return Mode("phugoid", pair, float(wn), float(zeta)), float(math.sqrt(2 * best.cost / len(t)))


def jsbsim_phugoid(model: str, airspeed_fps: float, altitude_ft: float) -> tuple[Mode, float]:
    """JSBSim's phugoid as the FDM flies it, controls fixed and the engine free: after an elevator pulse
    from the full trim (:data:`PULSE_NORM` for :data:`PULSE_S`), :func:`fit_phugoid` of the true airspeed
    from :data:`FIT_FROM_S` to :data:`RESPONSE_S`. FGLinearization holds the engine's rpm as a state of
    its own (its rpm mode has a time constant of minutes, where the engine answers a throttle step in
    two 0.66 s lags), and its phugoid damping departs from the flown one at low speed (docs/jsbsim.md):
    this is the reference the open-loop fidelity check judges against. Returns the mode and the fit's rms
    residual (ft/s)."""
    from .jsbsim.plant import JSBSimPlant

    plant = JSBSimPlant(model)
    try:
        fdm = plant.trimmed_fdm(airspeed_fps, altitude_ft)
        dt = fdm.get_delta_t()
        cmd, vt = "fcs/elevator-cmd-norm", "velocities/vt-fps"
        e0 = fdm[cmd]
        n = int(round(RESPONSE_S / dt))
        t, V = np.empty(n), np.empty(n)
        for k in range(n):
            fdm[cmd] = e0 + (PULSE_NORM if k * dt < PULSE_S else 0.0)
            fdm.run()
            t[k], V[k] = (k + 1) * dt, fdm[vt]
    finally:
        plant.close()
    keep = (t >= FIT_FROM_S) & (np.arange(n) % max(1, int(round(FIT_DT_S / dt))) == 0)
    return fit_phugoid(t[keep], V[keep])
