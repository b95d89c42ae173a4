"""The paper's analytic plant: Eqs. (1)-(2) with the actuators of Eqs. (40)-(41), RK4.

The integrated state is (U, W, Q, theta, elevator, elevator rate, thrust). The
elevator command passes the rate limiter once per step and is held over it; the
step is split into RK4 sub-steps short enough for the elevator servo
(``wn * h <= 0.5``), so the servo stays accurate at the scenario's control rate.
"""
from __future__ import annotations

import math

from .actuators import Actuators
from .aircraft import AircraftData
from .longitudinal import LongitudinalDynamics
from .plant import PLANT_FAILURE_KINDS, Envelope, StepResult
from .states import Controls, LongitudinalState, Observation
from .trim import TrimPoint, trim_level_flight


class AnalyticPlant:
    """3-DOF longitudinal plant of the paper; implements :class:`~aircraft_models.plant.Plant`."""

    name = "analytic"

    def __init__(self, aircraft: AircraftData, envelope: Envelope | None = None) -> None:
        self.aircraft = aircraft
        self.act = Actuators(aircraft.actuators)
        self.envelope = envelope or Envelope()
        self.dyn: LongitudinalDynamics | None = None
        self._x: list[float] = []
        self._de_limited = 0.0  # rate limiter output, rad

    def trim(self, airspeed_fps: float, altitude_ft: float) -> TrimPoint:
        return trim_level_flight(self.aircraft, airspeed_fps, altitude_ft)

    def reset(self, trim: TrimPoint, initial: LongitudinalState) -> Observation:
        self.dyn = LongitudinalDynamics(self.aircraft, trim.altitude_ft, trim.state.U)
        de, T = trim.controls
        self._x = [*map(float, initial), de, 0.0, T]
        self._de_limited = de
        return self._observe(self._x)

    def set_failure(self, kind: str, factor: float) -> None:
        if kind not in PLANT_FAILURE_KINDS:
            raise ValueError(f"unknown plant failure kind {kind!r}")
        setattr(self.dyn, {"thrust_scale": "thrust_scale", "elevator_scale": "elevator_scale",
                           "cm_alpha_true": "cm_alpha_scale"}[kind], float(factor))

    def telemetry(self) -> dict[str, float]:
        return {}

    def close(self) -> None:
        pass

    # -- integration -------------------------------------------------------------
    def _rhs(self, x: list[float], de_cmd: float, T_cmd: float) -> tuple[float, ...]:
        U, W, Q, th, de, de_rate, T = x
        d = self.dyn.derivatives(U, W, Q, th, de, T)
        return (d[0], d[1], d[2], d[3], de_rate, self.act.servo_accel(de_cmd, de, de_rate),
                self.act.engine_rate(T_cmd, T))

    def step(self, command: Controls, dt: float) -> StepResult:
        act = self.act
        self._de_limited = act.rate_limit(self._de_limited, command.elevator, dt)
        de_cmd, T_cmd = self._de_limited, act.clip_thrust(command.thrust)
        n = max(1, math.ceil(dt * act.wn / 0.5))
        h = dt / n
        x = self._x
        rhs = self._rhs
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
            return StepResult(Observation(state, math.nan, math.nan, Controls(x[4], x[6] * self.dyn.thrust_scale)),
                              True, reason)
        return StepResult(self._observe(x))

    def _observe(self, x: list[float]) -> Observation:
        state = LongitudinalState(x[0], x[1], x[2], x[3])
        Udot, _, Qdot, _ = self.dyn.derivatives(x[0], x[1], x[2], x[3], x[4], x[6])
        # achieved thrust is what acts on the airframe: the engine's output times its failure factor
        return Observation(state, Udot, Qdot, Controls(x[4], x[6] * self.dyn.thrust_scale))
