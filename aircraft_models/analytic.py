"""The paper's analytic plant: Eqs. 1-2 with the actuators of Eqs. 40-41, RK4.

The integrated state is (U, W, Q, theta, elevator, elevator rate, engine, engine stage): the
engine's lagged state of Eq. 41 and, for a two-stage engine (``engine_lag_stages: 2``), the first
lag's output (for one stage it follows the command, unused). The
elevator command passes the rate limiter once per step and is held over it; the
step is split into RK4 sub-steps short enough for the elevator servo
(``wn * h <= 0.5``), so the servo stays accurate at the scenario's control rate.

Faults (:class:`~aircraft_models.failures.PlantFaults`): scales act in Eqs. 1-2
(:class:`~aircraft_models.longitudinal.LongitudinalDynamics`); a stuck elevator
freezes the servo state (surface and rate), an extra rate limit lowers the rate
limiter's, an offset is added to the surface the aerodynamics see. Wind
(:class:`~aircraft_models.wind.BodyWind`) is evaluated once per control step and
held over it.

:meth:`AnalyticPlant.compiled_view` gives the plant to a compiled loop
(:mod:`harness.loop.fastloop`) as arrays: the state, the actuators' and the envelope's constants, the
constants of Eqs. 1-2 and the fault state as :func:`step_kernel` reads them, and the wind's tables.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .actuators import Actuators, engine_rate_kernel, servo_accel_kernel, servo_substeps
from .aircraft import AircraftData
from .failures import HEALTHY, PlantFaults
from .jit import kernel
from .longitudinal import LongitudinalDynamics, derivatives_kernel, engine_thrust_kernel
from .plant import Envelope, PlantError, StepResult
from .states import Controls, LongitudinalState, Observation
from .trim import TrimPoint, trim_level_flight
from .wind import AtmosphereSpec, BodyWind

__all__ = ["AnalyticPlant", "rates_kernel", "rhs_kernel", "step_into_kernel", "step_kernel", "substeps"]
#: the actuators' constants in :attr:`AnalyticView.actuators`, in order
ACTUATOR_COLUMNS = ("wn2", "two_zeta_wn", "inv_tau", "de_min", "de_max", "T_min", "T_max", "rate", "two_stage")
#: the length of the integrated state (the module docstring)
N_STATE = 8
#: the fault state as a compiled step reads it (:meth:`AnalyticPlant.fault_rows`): the elevator stuck (0/1),
#: its offset (rad), the rate limit in force (rad/s), whether a stuck position is given (0/1) and which (rad)
FAULT_COLUMNS = ("elevator_stuck", "elevator_offset_rad", "rate_limit_rad_s", "stuck_at_given", "stuck_at_rad")


@dataclass(frozen=True)
class AnalyticWind:
    """:class:`~aircraft_models.wind.BodyWind` as a compiled loop evaluates it (:meth:`BodyWind.at`'s terms).

    ``steady``: (headwind, vertical) ft/s, or None; ``gusts`` (g, 4): time, length s, u, w ft/s;
    ``turbulence``: the Dryden generator's state and matrices (u, x (2), a_u, b_u, Ad (4), Ld (4), C (2)),
    or None, acting from ``turbulence_after_s``.
    """

    steady: tuple[float, float] | None
    gusts: np.ndarray
    turbulence: np.ndarray | None
    turbulence_after_s: float
    _body: BodyWind

    def draws(self, n: int) -> np.ndarray:
        """The turbulence's unit draws of ``n`` steps (n, 3), as :meth:`DrydenGenerator.sample` takes them
        from the plant's generator (an empty array without turbulence)."""
        g = self._body.turb
        return g.rng.standard_normal((n, 3)) if g is not None else np.zeros((0, 3))


@dataclass(frozen=True)
class AnalyticView:
    """The analytic plant after :meth:`AnalyticPlant.reset` (and ``set_atmosphere``), as a compiled loop
    flies it: ``x`` the integrated state (see the module docstring), ``actuators``
    (:data:`ACTUATOR_COLUMNS`), ``substeps`` RK4 sub-steps a control step, ``limits`` the envelope
    (:attr:`Envelope.limits`), ``faults`` the fault state that ``p`` (the constants of Eqs. 1-2,
    :attr:`LongitudinalDynamics.p`) and ``fault_row`` (:data:`FAULT_COLUMNS`) are for, ``wind`` None in still air.
    """

    x: np.ndarray
    actuators: np.ndarray
    substeps: int
    limits: np.ndarray
    faults: PlantFaults
    p: np.ndarray
    fault_row: np.ndarray
    wind: AnalyticWind | None


class AnalyticPlant:
    """3-DOF longitudinal plant of the paper; implements :class:`~aircraft_models.plant.Plant`."""

    name = "analytic"

    def __init__(self, aircraft: AircraftData, envelope: Envelope | None = None) -> None:
        self.aircraft = aircraft
        self.act = Actuators(aircraft.actuators)
        self.envelope = envelope or Envelope.from_data(aircraft.envelope)
        self.dyn: LongitudinalDynamics | None = None
        self._x = np.zeros(N_STATE)
        self._de_limited = 0.0  # rate limiter output, rad
        self.faults = HEALTHY
        self._wind: BodyWind | None = None
        self._t = 0.0
        self._uw = (0.0, 0.0)
        self._closed = False

    def _check_open(self) -> None:
        if self._closed:
            raise PlantError("analytic plant used after close()")

    def trim(self, airspeed_fps: float, altitude_ft: float) -> TrimPoint:
        """Level-flight trim of the aircraft's equations (:func:`~aircraft_models.trim.trim_level_flight`)."""
        self._check_open()
        return trim_level_flight(self.aircraft, airspeed_fps, altitude_ft)

    def reset(self, trim: TrimPoint, initial: LongitudinalState) -> Observation:
        """Start a run from ``initial`` with the actuators at the trim's controls (:meth:`Plant.reset`)."""
        self._check_open()
        self.dyn = LongitudinalDynamics(self.aircraft, trim.altitude_ft, trim.state.U)
        self.act = Actuators(self.aircraft.actuators, self.aircraft.thrust_ceiling(trim.airspeed_fps, trim.altitude_ft))
        de, T = trim.controls
        self._x = np.array([*map(float, initial), de, 0.0, T, T])  # the engine at the trim's thrust
        self._de_limited = de
        self.faults, self._wind, self._t, self._uw = HEALTHY, None, 0.0, (0.0, 0.0)
        return self._observe(self._x)

    def set_faults(self, faults: PlantFaults) -> None:
        """Fly in the fault state ``faults`` from now on (:meth:`Plant.set_faults`)."""
        if self.dyn is None:
            raise PlantError("set_faults before reset(): a run starts healthy, failures act during it")
        d, a, base = self.dyn, self.aircraft, self.faults
        d.thrust_scale, d.elevator_scale, d.cm_alpha_scale = faults.thrust_scale, faults.elevator_scale, \
            faults.cm_alpha_scale
        d.CLa = a.aero.CL_alpha * faults.cl_alpha_scale
        d.Cmq = a.aero.Cm_q * faults.cm_q_scale
        d.m = a.mass.mass_slug * faults.mass_scale
        d.iyy = a.mass.iyy_slugft2 * faults.iyy_scale
        if faults.elevator_stuck and not base.elevator_stuck:  # sticks now: where it is, or at the given position
            if faults.elevator_stuck_rad is not None:
                self._x[4] = faults.elevator_stuck_rad
            self._x[5] = 0.0
        self.faults = faults

    def set_atmosphere(self, spec: AtmosphereSpec, airspeed_fps: float, altitude_ft: float, dt_s: float,
                       seed) -> None:
        """Fly the rest of the run in this atmosphere (:meth:`Plant.set_atmosphere`)."""
        if self.dyn is None:
            raise PlantError("set_atmosphere before reset()")
        self._wind = BodyWind(spec, airspeed_fps, altitude_ft, dt_s, seed) if spec.active else None

    def wind_body(self) -> tuple[float, float]:
        """The body-axis wind (u, w), ft/s, over the last step."""
        return self._uw

    def telemetry(self) -> dict[str, float]:
        """Nothing beyond the logged channels: an empty mapping."""
        return {}

    def fault_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The current fault state as a compiled step reads it (after :meth:`reset`).

        Returns
        -------
        (the constants of Eqs. 1-2 under it, its row of :data:`FAULT_COLUMNS`)
        """
        if self.dyn is None:
            raise PlantError("fault_rows before reset()")
        f = self.faults
        row = (float(f.elevator_stuck), float(f.elevator_offset_rad), min(self.act.rate, f.elevator_rate_limit_rad_s),
               float(f.elevator_stuck_rad is not None), float(f.elevator_stuck_rad or 0.0))
        return self.dyn.p.copy(), np.array(row)

    def compiled_view(self, dt_s: float) -> AnalyticView:
        """The plant as reset, in its atmosphere, for a compiled loop at control step ``dt_s``.

        Parameters
        ----------
        dt_s : the control step, s

        Returns
        -------
        the :class:`AnalyticView`
        """
        p, row = self.fault_rows()
        a = self.act
        wind = None
        if self._wind is not None:
            spec, g = self._wind.spec, self._wind.turb
            wind = AnalyticWind(
                None if spec.wind is None else (spec.wind.headwind_fps, spec.wind.vertical_fps),
                np.array([(q.time_s, q.length_s, q.u_fps, q.w_fps) for q in spec.gusts]).reshape(-1, 4),
                None if g is None else np.array([g.u, *g.x, g.a_u, g.b_u, *g.Ad.ravel(), *g.Ld.ravel(), *g.C]),
                spec.turbulence.after_s if spec.turbulence is not None else math.inf, self._wind)
        return AnalyticView(self._x.copy(), np.array([a.wn2, a.two_zeta_wn, a.inv_tau, a.de_min, a.de_max, a.T_min,
                                                      a.T_max, a.rate, a.two_stage]), substeps(dt_s, a.wn),
                            np.array(self.envelope.limits), self.faults, p, row, wind)

    def close(self) -> None:
        """Release the plant; using it afterwards raises PlantError."""
        self._closed, self.dyn = True, None

    # -- integration -------------------------------------------------------------
    def step(self, command: Controls, dt: float) -> StepResult:
        """Advance ``dt`` s holding the command (RK4 of Eqs. 1-2 with the actuators of Eqs. 40-41)."""
        if self.dyn is None or not 0.0 < dt < math.inf:  # the same misuse JSBSim refuses, refused alike
            self._check_open()
            if self.dyn is None:
                raise PlantError("analytic plant stepped before reset()")
            raise PlantError(f"control step must be positive and finite, got {dt!r}")
        act = self.act
        f = self.faults
        if self._wind is not None:
            self._uw = self.dyn.u_wind, self.dyn.w_wind = self._wind.at(self._t, self._x[3])
        self._t += dt
        self._de_limited = act.rate_limit(self._de_limited, command.elevator, dt,
                                          min(act.rate, f.elevator_rate_limit_rad_s))
        try:
            x = step_kernel(self.dyn.p, self._x, self._de_limited, act.clip_thrust(command.thrust), dt,
                            substeps(dt, act.wn), act.wn2, act.two_zeta_wn, act.inv_tau, act.two_stage, act.de_min,
                            act.de_max, f.elevator_stuck, f.elevator_offset_rad)
        except (OverflowError, ValueError, ZeroDivisionError) as exc:  # only without the JIT
            return StepResult(self._observe(self._x), True, f"plant arithmetic failed: {exc}")
        self._x = x
        state = LongitudinalState(*x[:4].tolist())
        reason = self.envelope.violation(state)
        if reason:
            return StepResult(Observation(state, math.nan, math.nan,
                                          Controls(float(x[4]) + f.elevator_offset_rad,
                                                   self._thrust(x) * self.dyn.thrust_scale)),
                              True, reason)
        return StepResult(self._observe(x))

    def _thrust(self, x: np.ndarray) -> float:
        """The propeller's thrust, lbf (:func:`~aircraft_models.longitudinal.engine_thrust_kernel`)."""
        return float(engine_thrust_kernel(self.dyn.p, float(x[6]), float(x[0])))

    def _observe(self, x: np.ndarray) -> Observation:
        U, W, Q, th, de = x[:5].tolist()
        T = self._thrust(x)
        de += self.faults.elevator_offset_rad  # the surface the air sees
        Udot, _, Qdot, _ = self.dyn.derivatives(U, W, Q, th, de, T)
        # achieved thrust is what acts on the airframe: the engine's output times its failure factor
        return Observation(LongitudinalState(U, W, Q, th), Udot, Qdot, Controls(de, T * self.dyn.thrust_scale))


def substeps(dt: float, wn: float) -> int:
    """RK4 sub-steps per control step, short enough for the elevator servo (wn h <= 0.5)."""
    return servo_substeps(dt, wn)


@kernel
def rhs_kernel(p, x, de_cmd, T_cmd, wn2, two_zeta_wn, inv_tau, two_stage, stuck, offset):
    """d/dt of the plant state ``x`` (module docstring) as an array: :func:`rates_kernel`."""
    out = np.empty(8)
    out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = rates_kernel(
        p, x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], de_cmd, T_cmd, wn2, two_zeta_wn, inv_tau, two_stage,
        stuck, offset)
    return out


@kernel
def rates_kernel(p, U, W, Q, th, de, de_rate, T_e, T_s, de_cmd, T_cmd, wn2, two_zeta_wn, inv_tau, two_stage, stuck,
                 offset):
    """d/dt of the plant state (module docstring), its eight entries as scalars and the rates as a tuple:
    Eqs. 1-2 with the surface offset ``offset`` and Eqs. 40-41; a ``stuck`` elevator servo does not move. The
    engine's lag (once, or ``two_stage`` twice) drives the propeller's thrust to the command at the present
    airspeed, as a throttle re-set each step does (:func:`~aircraft_models.longitudinal.engine_thrust_kernel`)."""
    T = engine_thrust_kernel(p, T_e, U)
    d = derivatives_kernel(p, U, W, Q, th, de + offset, T)
    if stuck:
        r4 = r5 = 0.0
    else:
        r4, r5 = de_rate, servo_accel_kernel(wn2, two_zeta_wn, de_cmd, de, de_rate)
    target = T_cmd - (T - T_e)  # the engine state whose thrust at this airspeed is the command
    r7 = engine_rate_kernel(inv_tau, target, T_s)
    r6 = engine_rate_kernel(inv_tau, T_s if two_stage else target, T_e)
    return d[0], d[1], d[2], d[3], r4, r5, r6, r7


@kernel
def step_kernel(p, x, de_cmd, T_cmd, dt, n, wn2, two_zeta_wn, inv_tau, two_stage, de_min, de_max, stuck, offset):
    """One control step: ``n`` RK4 sub-steps holding the rate-limited elevator command ``de_cmd`` and
    the clipped thrust command ``T_cmd``; the surface stops at its travel limits. Returns the new state
    (a new array): :func:`step_into_kernel`."""
    out = np.empty(8)
    step_into_kernel(p, x, out, de_cmd, T_cmd, dt, n, wn2, two_zeta_wn, inv_tau, two_stage, de_min, de_max, stuck,
                     offset)
    return out


@kernel
def step_into_kernel(p, x, out, de_cmd, T_cmd, dt, n, wn2, two_zeta_wn, inv_tau, two_stage, de_min, de_max, stuck,
                     offset):
    """:func:`step_kernel` writing the new state into ``out`` (which may be ``x``): a compiled loop keeps its
    state in one array. The stages are scalars: arrays of eight would be allocated nine times a sub-step."""
    h = dt / n
    hh, h6 = 0.5 * h, h / 6.0
    x0, x1, x2, x3, x4, x5, x6, x7 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    for _ in range(n):
        a0, a1, a2, a3, a4, a5, a6, a7 = rates_kernel(p, x0, x1, x2, x3, x4, x5, x6, x7, de_cmd, T_cmd, wn2,
                                                      two_zeta_wn, inv_tau, two_stage, stuck, offset)
        b0, b1, b2, b3, b4, b5, b6, b7 = rates_kernel(
            p, x0 + hh * a0, x1 + hh * a1, x2 + hh * a2, x3 + hh * a3, x4 + hh * a4, x5 + hh * a5, x6 + hh * a6,
            x7 + hh * a7, de_cmd, T_cmd, wn2, two_zeta_wn, inv_tau, two_stage, stuck, offset)
        c0, c1, c2, c3, c4, c5, c6, c7 = rates_kernel(
            p, x0 + hh * b0, x1 + hh * b1, x2 + hh * b2, x3 + hh * b3, x4 + hh * b4, x5 + hh * b5, x6 + hh * b6,
            x7 + hh * b7, de_cmd, T_cmd, wn2, two_zeta_wn, inv_tau, two_stage, stuck, offset)
        d0, d1, d2, d3, d4, d5, d6, d7 = rates_kernel(
            p, x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4, x5 + h * c5, x6 + h * c6,
            x7 + h * c7, de_cmd, T_cmd, wn2, two_zeta_wn, inv_tau, two_stage, stuck, offset)
        x0 = x0 + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
        x1 = x1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        x2 = x2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        x3 = x3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        x4 = x4 + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
        x5 = x5 + h6 * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
        x6 = x6 + h6 * (a6 + 2.0 * b6 + 2.0 * c6 + d6)
        x7 = x7 + h6 * (a7 + 2.0 * b7 + 2.0 * c7 + d7)
        if x4 > de_max or x4 < de_min:  # surface against its stop
            x4 = min(max(x4, de_min), de_max)
            x5 = 0.0
    out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = x0, x1, x2, x3, x4, x5, x6, x7
