"""The paper's analytic plant: Eqs. (1)-(2) with the actuators of Eqs. (40)-(41), RK4.

The integrated state is (U, W, Q, theta, elevator, elevator rate, thrust). The
elevator command passes the rate limiter once per step and is held over it; the
step is split into RK4 sub-steps short enough for the elevator servo
(``wn * h <= 0.5``), so the servo stays accurate at the scenario's control rate.

Faults (:class:`~aircraft_models.failures.PlantFaults`): scales act in Eqs. (1)-(2)
(:class:`~aircraft_models.longitudinal.LongitudinalDynamics`); a stuck elevator
freezes the servo state (surface and rate), an extra rate limit lowers the rate
limiter's, an offset is added to the surface the aerodynamics see. Wind
(:class:`~aircraft_models.wind.BodyWind`) is evaluated once per control step and
held over it.
"""
from __future__ import annotations

import math

from .actuators import Actuators
from .aircraft import AircraftData
from .failures import HEALTHY, PlantFaults
from .longitudinal import LongitudinalDynamics
from .plant import Envelope, PlantError, StepResult
from .states import Controls, LongitudinalState, Observation
from .trim import TrimPoint, trim_level_flight
from .wind import AtmosphereSpec, BodyWind


class AnalyticPlant:
    """3-DOF longitudinal plant of the paper; implements :class:`~aircraft_models.plant.Plant`."""

    name = "analytic"

    def __init__(self, aircraft: AircraftData, envelope: Envelope | None = None) -> None:
        self.aircraft = aircraft
        self.act = Actuators(aircraft.actuators)
        self.envelope = envelope or Envelope.from_data(aircraft.envelope)
        self.dyn: LongitudinalDynamics | None = None
        self._x: list[float] = []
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
        self._check_open()
        return trim_level_flight(self.aircraft, airspeed_fps, altitude_ft)

    def reset(self, trim: TrimPoint, initial: LongitudinalState) -> Observation:
        self._check_open()
        self.dyn = LongitudinalDynamics(self.aircraft, trim.altitude_ft, trim.state.U)
        de, T = trim.controls
        self._x = [*map(float, initial), de, 0.0, T]
        self._de_limited = de
        self.faults, self._wind, self._t, self._uw = HEALTHY, None, 0.0, (0.0, 0.0)
        return self._observe(self._x)

    def set_faults(self, faults: PlantFaults) -> None:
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
        if self.dyn is None:
            raise PlantError("set_atmosphere before reset()")
        self._wind = BodyWind(spec, airspeed_fps, altitude_ft, dt_s, seed) if spec.active else None

    def wind_body(self) -> tuple[float, float]:
        return self._uw

    def telemetry(self) -> dict[str, float]:
        return {}

    def close(self) -> None:
        self._closed, self.dyn = True, None

    # -- integration -------------------------------------------------------------
    def _rhs(self, x: list[float], de_cmd: float, T_cmd: float) -> tuple[float, ...]:
        U, W, Q, th, de, de_rate, T = x
        d = self.dyn.derivatives(U, W, Q, th, de, T)
        return (d[0], d[1], d[2], d[3], de_rate, self.act.servo_accel(de_cmd, de, de_rate),
                self.act.engine_rate(T_cmd, T))

    def _rhs_faulty(self, x: list[float], de_cmd: float, T_cmd: float) -> tuple[float, ...]:
        """:meth:`_rhs` with the elevator faults: surface offset, stuck servo."""
        U, W, Q, th, de, de_rate, T = x
        f = self.faults
        d = self.dyn.derivatives(U, W, Q, th, de + f.elevator_offset_rad, T)
        servo = (0.0, 0.0) if f.elevator_stuck else (de_rate, self.act.servo_accel(de_cmd, de, de_rate))
        return (d[0], d[1], d[2], d[3], servo[0], servo[1], self.act.engine_rate(T_cmd, T))

    def step(self, command: Controls, dt: float) -> StepResult:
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
        de_cmd, T_cmd = self._de_limited, act.clip_thrust(command.thrust)
        n = max(1, math.ceil(dt * act.wn / 0.5))
        h = dt / n
        x = self._x
        rhs = self._rhs if f is HEALTHY or not (f.elevator_stuck or f.elevator_offset_rad) else self._rhs_faulty
        try:
            for _ in range(n):
                k1 = rhs(x, de_cmd, T_cmd)
                k2 = rhs([a + 0.5 * h * b for a, b in zip(x, k1)], de_cmd, T_cmd)
                k3 = rhs([a + 0.5 * h * b for a, b in zip(x, k2)], de_cmd, T_cmd)
                k4 = rhs([a + h * b for a, b in zip(x, k3)], de_cmd, T_cmd)
                x = [a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
                if x[4] > act.de_max or x[4] < act.de_min:  # surface against its stop
                    x[4] = min(max(x[4], act.de_min), act.de_max)
                    x[5] = 0.0
        except (OverflowError, ValueError, ZeroDivisionError) as exc:
            return StepResult(self._observe(self._x), True, f"plant arithmetic failed: {exc}")
        self._x = x
        state = LongitudinalState(x[0], x[1], x[2], x[3])
        reason = self.envelope.violation(state)
        if reason:
            return StepResult(Observation(state, math.nan, math.nan,
                                          Controls(x[4] + f.elevator_offset_rad, x[6] * self.dyn.thrust_scale)),
                              True, reason)
        return StepResult(self._observe(x))

    def _observe(self, x: list[float]) -> Observation:
        state = LongitudinalState(x[0], x[1], x[2], x[3])
        de = x[4] + self.faults.elevator_offset_rad  # the surface the air sees
        Udot, _, Qdot, _ = self.dyn.derivatives(x[0], x[1], x[2], x[3], de, x[6])
        # achieved thrust is what acts on the airframe: the engine's output times its failure factor
        return Observation(state, Udot, Qdot, Controls(de, x[6] * self.dyn.thrust_scale))
