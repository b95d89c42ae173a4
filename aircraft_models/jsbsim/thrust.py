"""The FDM's steady thrust over (throttle, airspeed), and its inverse."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..jit import kernel
from ..plant import PlantError
from .properties import PROPERTIES
from .settings import JSBSimSettings

if TYPE_CHECKING:
    import jsbsim

__all__ = ["ThrustMap", "throttle_kernel"]


class ThrustMap:
    """Steady thrust of the FDM over (throttle, forward airspeed), and its inverse.

    Built from the FDM itself on a separate instance held at each airspeed (the
    aircraft re-initialised every step, the engine left running): JSBSim's
    steady-state solver gives a first guess, then the engine is marched until
    its thrust stops changing. (The solver alone is 5-11% off at full throttle
    above 160 ft/s.) For each airspeed the branch of rising thrust is inverted
    on a regular thrust grid; :meth:`throttle` interpolates that bilinearly.
    """

    def __init__(self, throttles: list[float], speeds: list[float], thrust: list[list[float]],
                 thrust_step: float) -> None:
        self.throttles, self.speeds, self.thrust = throttles, speeds, thrust  # thrust[i_speed][i_throttle]
        lo = min(min(col) for col in thrust)
        hi = max(max(col) for col in thrust)
        self.T0, self.dT = lo, thrust_step
        n = int(math.ceil((hi - lo) / thrust_step)) + 1
        grid = [lo + k * thrust_step for k in range(n)]
        inv = [_invert_column(throttles, col, grid) for col in thrust]
        # rows[k_thrust, j_speed]: the inverse on the (thrust, speed) grid, as the compiled loop reads it
        self.rows = np.array([[inv[j][k] for j in range(len(speeds))] for k in range(n)], dtype=float)
        self.U0, self.dU = float(speeds[0]), float(speeds[1] - speeds[0])
        self.T0, self.dT = float(self.T0), float(self.dT)
        self._nk, self._nj = n, len(speeds)

    def thrust_at(self, throttle: float, U: float) -> float:
        """Steady thrust (lbf) by bilinear interpolation of the forward map."""
        j, fj = _cell(U, self.U0, self.dU, self._nj)
        i, fi = _cell(throttle, self.throttles[0], self.throttles[1] - self.throttles[0], len(self.throttles))
        a = self.thrust[j][i] + fi * (self.thrust[j][i + 1] - self.thrust[j][i])
        b = self.thrust[j + 1][i] + fi * (self.thrust[j + 1][i + 1] - self.thrust[j + 1][i])
        return a + fj * (b - a)

    def max_thrust(self, U: float) -> float:
        """The largest steady thrust at forward airspeed ``U``, lbf (full throttle, interpolated)."""
        j, fj = _cell(U, self.U0, self.dU, self._nj)
        return max(self.thrust[j]) * (1 - fj) + max(self.thrust[j + 1]) * fj

    def throttle(self, thrust: float, U: float) -> float:
        """Throttle (0..1) whose steady thrust at forward airspeed U is ``thrust`` (saturating):
        :func:`throttle_kernel`."""
        return throttle_kernel(self.rows, self.T0, self.dT, self.U0, self.dU, float(thrust), float(U))

    @classmethod
    def build(cls, fdm: "jsbsim.FGFDMExec", altitude_ft: float, s: JSBSimSettings) -> "ThrustMap":
        """Measure the map on ``fdm`` at ``altitude_ft`` over the settings' throttle and airspeed grid."""
        n_th = int(round(1.0 / s.map_throttle_step))
        throttles = [k / n_th for k in range(n_th + 1)]
        n_u = int(round((s.map_airspeed_max_fps - s.map_airspeed_min_fps) / s.map_airspeed_step_fps))
        speeds = [s.map_airspeed_min_fps + k * s.map_airspeed_step_fps for k in range(n_u + 1)]
        p = PROPERTIES
        thrust_node = fdm.get_property_manager().get_node(p["thrust"])
        fdm.set_dt(s.map_march_dt_s)
        table = []
        for U in speeds:
            for key, value in (("ic_h", altitude_ft), ("ic_u", U), ("ic_v", 0.0), ("ic_w", 0.0),
                               ("ic_theta", 0.0), ("ic_phi", 0.0)):
                fdm[p[key]] = value
            fdm.run_ic()
            fdm[p["engine_running"]] = -1
            col = []
            for th in throttles:
                fdm[p["throttle_cmd"]] = th
                fdm.run_ic()  # evaluates the FCS, so the engine sees the new throttle
                fdm.get_propulsion().get_steady_state()
                fdm.run_ic()
                last, calm = thrust_node.get_double_value(), 0
                for _ in range(s.map_march_max_steps):
                    fdm.run()
                    fdm.run_ic()  # back to the held airspeed; the engine keeps its rpm
                    T = thrust_node.get_double_value()
                    calm = calm + 1 if abs(T - last) < s.map_march_tol_lbf else 0
                    last = T
                    if calm >= s.map_march_calm_steps:
                        break
                else:
                    raise PlantError(f"thrust map: engine found no steady state at throttle {th:g}, "
                                     f"{U:g} ft/s, {altitude_ft:g} ft")
                col.append(last)
            table.append(col)
        return cls(throttles, speeds, table, s.map_thrust_step_lbf)


@kernel
def throttle_kernel(rows, T0, dT, U0, dU, thrust, U):
    """The inverted thrust map: bilinear in (thrust, forward airspeed) on the grid ``rows[k_thrust, j_speed]``
    (``T0 + k dT``, ``U0 + j dU``), clamped to its edges; the throttle 0..1 (:class:`ThrustMap`)."""
    nk, nj = rows.shape[0], rows.shape[1]
    x = (U - U0) / dU
    j = 0 if x < 0.0 else min(int(x), nj - 2)
    fj = min(max(x - j, 0.0), 1.0)
    y = (thrust - T0) / dT
    k = 0 if y < 0.0 else min(int(y), nk - 2)
    fk = min(max(y - k, 0.0), 1.0)
    a = rows[k, j] + fj * (rows[k, j + 1] - rows[k, j])
    b = rows[k + 1, j] + fj * (rows[k + 1, j + 1] - rows[k + 1, j])
    return a + fk * (b - a)


def _cell(x: float, x0: float, dx: float, n: int) -> tuple[int, float]:
    u = (x - x0) / dx
    i = 0 if u < 0.0 else min(int(u), n - 2)
    return i, min(max(u - i, 0.0), 1.0)


def _invert_column(throttles: list[float], thrust: list[float], grid: list[float]) -> list[float]:
    """Throttle for each grid thrust along the rising branch (from the minimum thrust up), clipped."""
    i0 = min(range(len(thrust)), key=thrust.__getitem__)
    th, T = [throttles[i0]], [thrust[i0]]
    for i in range(i0 + 1, len(thrust)):
        if thrust[i] > T[-1]:  # keep the branch strictly rising (a flat or falling top is saturation)
            th.append(throttles[i])
            T.append(thrust[i])
    out = []
    for g in grid:
        if g <= T[0]:
            out.append(th[0])
        elif g >= T[-1]:
            out.append(th[-1])
        else:
            k = next(k for k in range(1, len(T)) if T[k] >= g)
            out.append(th[k - 1] + (g - T[k - 1]) / (T[k] - T[k - 1]) * (th[k] - th[k - 1]))
    return out


