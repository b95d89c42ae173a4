"""The adapter's numbers (thrust-map grid, lateral hold gains, FDM rate)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JSBSimSettings:
    """The adapter's numbers, in one place (units in the names)."""

    fdm_rate_hz: float = 120.0  # JSBSim's nominal rate; the FDM step is dt / ceil(dt * rate)
    # thrust map grid: throttle 0..1 by this step, forward airspeed over this range by this step
    map_throttle_step: float = 0.025
    map_airspeed_min_fps: float = 100.0
    map_airspeed_max_fps: float = 250.0
    map_airspeed_step_fps: float = 10.0
    map_thrust_step_lbf: float = 2.5  # grid of the inverted map
    map_march_dt_s: float = 0.02  # engine marching step after JSBSim's steady-state guess
    map_march_tol_lbf: float = 0.01  # steady when the thrust changes less than this per march step...
    map_march_calm_steps: int = 3  # ...for this many steps in a row
    map_march_max_steps: int = 400
    # lateral hold, per unit of aileron / rudder command (norm) per rad or rad/s
    k_phi: float = 4.0
    k_phi_integral: float = 1.0  # per rad s: removes the bank a changed propeller torque leaves
    k_p: float = 1.0
    k_beta: float = 8.0
    k_r: float = 2.0
    reset_match_tol: float = 1e-9  # initial state within this of the trim: no re-initialisation


SETTINGS = JSBSimSettings()

