"""Trim of the analytic plant: level flight, and the steady state at a commanded (U, theta).

Trim is posed as a residual (the rigid-body accelerations) that scipy drives to
zero; the result is a :class:`TrimPoint`, or a :class:`TrimError` naming the
condition when no physical solution exists.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .aircraft import AircraftData
from .longitudinal import LongitudinalDynamics
from .states import Controls, LongitudinalState

__all__ = ["TrimError", "TrimPoint", "keep_on_disk", "nearest_steady_point", "steady_point", "steady_state",
           "trim_level_flight"]


class TrimError(ValueError):
    """No steady state exists (or the solver found none) at the requested condition."""


@dataclass(frozen=True)
class TrimPoint:
    """A steady flight condition: states, controls and the residual left by the solver."""

    state: LongitudinalState
    controls: Controls
    altitude_ft: float
    residual: float  # max |acceleration| left, ft/s^2 and rad/s^2

    @property
    def airspeed_fps(self) -> float:
        """True airspeed, ft/s: the norm of (U, W)."""
        return math.hypot(self.state.U, self.state.W)

    @property
    def alpha(self) -> float:
        """Angle of attack, rad: atan2(W, U)."""
        return math.atan2(self.state.W, self.state.U)

    def as_dict(self) -> dict[str, float]:
        """Display units: ft/s, deg, deg/s, lbf."""
        s, c = self.state, self.controls
        return {
            "airspeed_fps": self.airspeed_fps, "altitude_ft": self.altitude_ft,
            "U_fps": s.U, "W_fps": s.W, "Q_dps": math.degrees(s.Q), "theta_deg": math.degrees(s.theta),
            "alpha_deg": math.degrees(self.alpha), "elevator_deg": math.degrees(c.elevator),
            "thrust_lbf": c.thrust, "residual": self.residual,
        }


def _check_limits(aircraft: AircraftData, de: float, T: float, what: str, V: float, h: float) -> None:
    act = aircraft.actuators
    T_max = aircraft.thrust_ceiling(V, h)
    if not act.thrust_min_lbf <= T <= T_max:
        raise TrimError(f"{what}: needs thrust {T:.1f} lbf, outside "
                        f"[{act.thrust_min_lbf:g}, {T_max:g}] lbf of {aircraft.name}")
    de_deg = math.degrees(de)
    if not act.elevator_min_deg <= de_deg <= act.elevator_max_deg:
        raise TrimError(f"{what}: needs elevator {de_deg:.2f} deg, outside "
                        f"[{act.elevator_min_deg}, {act.elevator_max_deg}] deg of {aircraft.name}")


#: whether the solves are kept in the user cache too (:func:`keep_on_disk`)
_ON_DISK = False


def keep_on_disk(on: bool = True) -> bool:
    """Keep the solves in the user cache (:mod:`aircraft_models.cache`), TrimErrors too, so that a process that
    meets them again imports no scipy.optimize (about 0.25 s) and loads no compiled residual: ``harness run``
    turns it on for its few solves; a campaign's many dispersed ones stay in memory only, not a file each.
    Returns the setting before."""
    global _ON_DISK
    was, _ON_DISK = _ON_DISK, on
    return was


def _kept(kind: str, aircraft: AircraftData, args: list, solve: Callable[[], TrimPoint]) -> TrimPoint:
    """``solve()``, or its TrimPoint (or TrimError) from the user cache when :func:`keep_on_disk` is on; the key:
    the aircraft's name and numbers, ``args`` (exact floats), the solving code and the libraries."""
    if not _ON_DISK:
        return solve()
    from importlib.metadata import version

    import numba

    from .cache import cached_json, source_hash

    def compute() -> dict:
        try:
            return {"trim": _floats(solve())}
        except TrimError as exc:
            return {"error": str(exc)}

    key = {"kind": kind, "aircraft": aircraft.name, "data": aircraft.content_hash(), "args": args,
           "code": source_hash("aircraft_models"),
           "numpy": np.__version__, "numba": numba.__version__, "scipy": version("scipy")}
    v = cached_json("analytic-trim", key, compute)
    if "error" in v:
        raise TrimError(v["error"])
    U, W, Q, theta, de, T, h, res = v["trim"]
    return TrimPoint(LongitudinalState(U, W, Q, theta), Controls(de, T), h, res)


def _floats(tp: TrimPoint | None) -> list | None:
    """A TrimPoint's numbers, as :func:`_kept` stores them."""
    return None if tp is None else [*tp.state, *tp.controls, tp.altitude_ft, tp.residual]


# Trims are pure functions of frozen data and floats, asked again for every run of a campaign at one
# condition (the plant's trim, the controllers' model, the desired values, SNAC-NDI's commanded
# equilibrium): each solve is cached. A TrimError is not cached in memory; it is raised again.
@lru_cache(maxsize=1024)
def trim_level_flight(aircraft: AircraftData, airspeed_fps: float, altitude_ft: float,
                      U1_fps: float | None = None) -> TrimPoint:
    """Wings-level, constant-altitude flight (gamma = 0, Q = 0) at a true airspeed.

    Unknowns: alpha (= theta), elevator, thrust. ``U1_fps`` is the reference speed of
    the alpha-dot terms; it does not affect a steady state.

    Parameters
    ----------
    aircraft : AircraftData
        The aircraft whose equations (Eqs. 1-2) are trimmed.
    airspeed_fps : float
        True airspeed, ft/s.
    altitude_ft : float
        Pressure altitude, ft.
    U1_fps : float, optional
        Reference speed of the alpha-dot terms (default ``airspeed_fps``).

    Returns
    -------
    TrimPoint
        The steady state and controls (Table 1 for the paper's aircraft).

    Raises
    ------
    TrimError
        No steady state, or one outside the thrust or elevator range.
    """
    return _kept("level", aircraft, [airspeed_fps, altitude_ft, U1_fps],
                 lambda: _level_flight(aircraft, airspeed_fps, altitude_ft, U1_fps))


def _level_flight(aircraft: AircraftData, airspeed_fps: float, altitude_ft: float, U1_fps: float | None) -> TrimPoint:
    from scipy.optimize import root

    what = f"trim of {aircraft.name} at {airspeed_fps:g} ft/s, {altitude_ft:g} ft"
    if airspeed_fps <= 0:
        raise TrimError(f"{what}: airspeed must be positive")
    dyn = LongitudinalDynamics(aircraft, altitude_ft, U1_fps or airspeed_fps)
    V = airspeed_fps

    def residual(z: np.ndarray) -> list[float]:
        alpha, de, T = z
        d = dyn.derivatives(V * math.cos(alpha), V * math.sin(alpha), 0.0, alpha, de, T)
        return [d[0], d[1], d[2] * 100.0]  # scale Qdot to ft/s^2-like magnitude

    T_guess = 0.5 * dyn.rho * V * V * aircraft.geometry.wing_area_ft2 * aircraft.aero.CD0 * 1.3
    sol = root(residual, [0.03, 0.0, T_guess], method="hybr", options={"xtol": 1e-13})
    alpha, de, T = (float(v) for v in sol.x)
    res = float(np.max(np.abs(residual(sol.x))))
    if not sol.success:
        raise TrimError(f"{what}: no level-flight solution (the solver: {sol.message.strip()})")
    if abs(alpha) > math.radians(20):
        raise TrimError(f"{what}: no level-flight solution within the model's range: it needs an angle of "
                        f"attack of {math.degrees(alpha):.1f} deg (beyond 20 deg: too slow to fly level)")
    if res > 1e-8:
        raise TrimError(f"{what}: no level-flight solution: the forces do not balance (residual {res:.2e})")
    _check_limits(aircraft, de, T, what, V, altitude_ft)
    state = LongitudinalState(V * math.cos(alpha), V * math.sin(alpha), 0.0, alpha)
    return TrimPoint(state, Controls(de, T), altitude_ft, res)


@lru_cache(maxsize=1024)
def steady_state(aircraft: AircraftData, U_fps: float, theta: float, altitude_ft: float,
                 U1_fps: float, guess: TrimPoint | None = None) -> TrimPoint:
    """Steady state with U and theta held at given values (the commanded outputs).

    Solves Eq. 1 with all derivatives zero for W, elevator and thrust: the
    "desired values" the paper's cost, Eq. 42, uses after a command.
    """
    return _kept("steady", aircraft, [U_fps, theta, altitude_ft, U1_fps, _floats(guess)],
                 lambda: _steady_state(aircraft, U_fps, theta, altitude_ft, U1_fps, guess))


def _steady_state(aircraft: AircraftData, U_fps: float, theta: float, altitude_ft: float, U1_fps: float,
                  guess: TrimPoint | None) -> TrimPoint:
    from scipy.optimize import root

    what = f"steady state of {aircraft.name} at U {U_fps:g} ft/s, theta {math.degrees(theta):g} deg"
    dyn = LongitudinalDynamics(aircraft, altitude_ft, U1_fps)

    def residual(z: np.ndarray) -> list[float]:
        W, de, T = z
        d = dyn.derivatives(U_fps, W, 0.0, theta, de, T)
        return [d[0], d[1], d[2] * 100.0]

    z0 = [guess.state.W, guess.controls.elevator, guess.controls.thrust] if guess else [U_fps * theta, 0.0, 200.0]
    sol = root(residual, z0, method="hybr", options={"xtol": 1e-13})
    res = float(np.max(np.abs(residual(sol.x))))
    # the residual decides: from a guess a hair off the answer (a command 1e-4 rad off the trim) hybr can
    # stop "not making good progress" at a residual of 1e-15, a solution all the same
    if res > 1e-8:
        if not sol.success:
            raise TrimError(f"{what}: no solution (the solver: {sol.message.strip()})")
        raise TrimError(f"{what}: no steady state: the forces do not balance (residual {res:.2e})")
    W, de, T = (float(v) for v in sol.x)
    _check_limits(aircraft, de, T, what, math.hypot(U_fps, W), altitude_ft)
    return TrimPoint(LongitudinalState(U_fps, W, 0.0, theta), Controls(de, T), altitude_ft, res)


def nearest_steady_point(aircraft: AircraftData, trim: TrimPoint, U: float, theta: float, altitude_ft: float,
                         tol: float = 1e-4) -> tuple[TrimPoint, float]:
    """The steady state nearest (U, theta) that exists, and the fraction of the way it lies: along the straight
    line in (U, theta) from ``trim`` towards (U, theta), the farthest point with a steady state inside the
    actuators' limits (bisection to ``tol`` of the way). A command the aircraft cannot hold (a climb the engine
    cannot sustain) keeps its direction and is flown as far as it can be. Fraction 1: (U, theta) itself."""
    try:
        return steady_point(aircraft, trim, U, theta, altitude_ft), 1.0
    except TrimError:
        pass
    U0, th0 = trim.state.U, trim.state.theta
    lo, hi, best = 0.0, 1.0, trim
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        try:
            best = steady_point(aircraft, trim, U0 + mid * (U - U0), th0 + mid * (theta - th0), altitude_ft)
            lo = mid
        except TrimError:
            hi = mid
    return best, lo


def steady_point(aircraft: AircraftData, trim: TrimPoint, U: float, theta: float, altitude_ft: float) -> TrimPoint:
    """The steady state at (U, theta) solved from ``trim`` (:func:`steady_state`); the trim itself, with no
    solve, when (U, theta) is the trim's."""
    if abs(U - trim.state.U) < 1e-9 and abs(theta - trim.state.theta) < 1e-12:
        return trim
    return steady_state(aircraft, U, theta, altitude_ft, trim.state.U, guess=trim)
