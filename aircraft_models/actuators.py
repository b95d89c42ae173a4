"""Actuator models: elevator rate limiter and servo (Eq. 40), engine lag (Eq. 41).

Continuous parts are right-hand sides the plant integrates with the rigid body;
the rate limiter is discrete, applied once per control step.
"""
from __future__ import annotations

import math

from .aircraft import ActuatorData
from .jit import kernel

__all__ = ["Actuators", "elevator_model_kernel", "engine_rate_kernel", "rate_limit_kernel", "servo_accel_kernel",
           "servo_substeps"]


@kernel
def rate_limit_kernel(previous, command, step):
    """The rate limiter: ``command`` reached from ``previous`` by at most ``step`` (rate x dt)."""
    d = command - previous
    return previous + (step if d > step else -step if d < -step else d)


@kernel
def servo_accel_kernel(wn2, two_zeta_wn, de_cmd, de, de_rate):
    """Eq. 40: the servo's surface acceleration, rad/s^2."""
    return wn2 * (de_cmd - de) - two_zeta_wn * de_rate


@kernel
def servo_substeps(dt, wn):
    """RK4 sub-steps per control step, short enough for the elevator servo (wn h <= 0.5)."""
    return max(1, math.ceil(dt * wn / 0.5))


@kernel
def elevator_model_kernel(de_lim, de, de_rate, de_cmd, dt, n, rate, wn2, two_zeta_wn, de_min, de_max):
    """The elevator chain over one control step holding ``de_cmd`` (rad): the rate limiter (``rate``
    rad/s, once per step), then ``n`` RK4 sub-steps of the servo of Eq. 40, the surface stopping at its
    travel limits, as the analytic plant integrates it. Returns the new (rate-limiter output, surface
    rad, surface rate rad/s)."""
    de_lim = rate_limit_kernel(de_lim, de_cmd, rate * dt)
    h = dt / n
    for _ in range(n):
        k1x, k1v = de_rate, servo_accel_kernel(wn2, two_zeta_wn, de_lim, de, de_rate)
        x2, v2 = de + 0.5 * h * k1x, de_rate + 0.5 * h * k1v
        k2x, k2v = v2, servo_accel_kernel(wn2, two_zeta_wn, de_lim, x2, v2)
        x3, v3 = de + 0.5 * h * k2x, de_rate + 0.5 * h * k2v
        k3x, k3v = v3, servo_accel_kernel(wn2, two_zeta_wn, de_lim, x3, v3)
        x4, v4 = de + h * k3x, de_rate + h * k3v
        k4x, k4v = v4, servo_accel_kernel(wn2, two_zeta_wn, de_lim, x4, v4)
        de = de + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        de_rate = de_rate + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        if de > de_max or de < de_min:  # surface against its stop
            de = min(max(de, de_min), de_max)
            de_rate = 0.0
    return de_lim, de, de_rate


@kernel
def engine_rate_kernel(inv_tau, thrust_cmd, thrust):
    """Eq. 41: dT/dt = (T_c - T)/tau, lbf/s."""
    return (thrust_cmd - thrust) * inv_tau


class Actuators:
    """Elevator: rate limiter -> second-order servo -> travel limits. Engine: first-order lag.

    Eq. 40: :math:`\\ddot\\delta_e = \\omega_n^2(\\delta_{e,c} - \\delta_e) - 2\\zeta\\omega_n\\dot\\delta_e`;
    Eq. 41: :math:`\\dot T = (T_c - T)/\\tau_{engine}`, with the thrust command clipped to the
    engine's [min, max]; an identified engine may take it twice in series (``two_stage``).
    """

    __slots__ = ("rate", "wn2", "two_zeta_wn", "de_min", "de_max", "inv_tau", "two_stage", "T_min", "T_max", "wn")

    def __init__(self, data: ActuatorData, thrust_max_lbf: float | None = None) -> None:
        self.rate = math.radians(data.elevator_rate_limit_dps)
        self.wn = data.elevator_servo_wn_rad_s
        self.wn2 = self.wn ** 2
        self.two_zeta_wn = 2.0 * data.elevator_servo_zeta * self.wn
        self.de_min, self.de_max = math.radians(data.elevator_min_deg), math.radians(data.elevator_max_deg)
        self.inv_tau = 1.0 / data.engine_time_constant_s
        self.two_stage = data.engine_lag_stages == 2  # Eq. 41 twice in series
        # the engine's ceiling: the data's, or the one at a run's condition (AircraftData.thrust_ceiling)
        self.T_min, self.T_max = data.thrust_min_lbf, thrust_max_lbf or data.thrust_max_lbf

    def rate_limit(self, previous: float, command: float, dt: float, rate: float | None = None) -> float:
        """The rate limiter's output after ``dt`` (rad), starting from ``previous``; ``rate`` (rad/s)
        replaces the healthy limit (a rate-limit failure)."""
        return rate_limit_kernel(previous, command, (self.rate if rate is None else rate) * dt)

    def clip_thrust(self, thrust_cmd: float) -> float:
        """A thrust command clipped to the engine's range, lbf."""
        return min(max(thrust_cmd, self.T_min), self.T_max)
