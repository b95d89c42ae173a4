"""JSBSim as a plant: the c172p (or c182) flown through the same interface as the analytic plant.

One FDM instance per run, silent, loaded from a sandboxed copy of the aircraft
definition that carries the failure properties (:mod:`.jsbsim_failures`).
What maps to what:

- **Trim**: JSBSim's full trim (``simulation/do_simple_trim = 1``) at the
  requested true airspeed and altitude, level flight, engine running, on a fresh
  instance (so every trim at one condition is bit-identical).
  ``jsbsim.TrimFailureError`` becomes :class:`~aircraft_models.trim.TrimError`.
- **Elevator** (rad, trailing edge down positive): mapped onto the definition's
  pitch chain ``surface = range(clip(elevator-cmd-norm + pitch-trim-cmd-norm, -1, 1))``
  (c172p: 23 deg per unit down, 28 deg up, gain 0.01745 per deg) so that
  ``fcs/elevator-pos-rad`` equals the command, clipped to the travel. The pitch
  trim found by the trim is held; the adapter writes ``elevator-cmd-norm``.
- **Thrust** (lbf): a (throttle, forward airspeed) map of the FDM's own steady
  thrust, inverted every control step at the current U (:class:`ThrustMap`).
  The engine's own dynamics (about two 0.65 s lags) act on it.
- **Reads**: U, W, Q, theta, udot, qdot, surface and thrust through cached
  property nodes. udot and qdot are JSBSim's, evaluated at the start of the last
  FDM sub-step (one sub-step, 5 ms at dt 0.01 s, behind the state).
- **Time**: the FDM steps at ``dt / ceil(dt * 120)`` (0.005 s for dt 0.01 s),
  so each control step is a whole number of FDM steps and both clocks agree.
- **Lateral hold**: aileron on bank angle and roll rate, rudder on sideslip and
  yaw rate, about the trim's values, keeps the run longitudinal
  (:class:`LateralHold`); logged through :meth:`JSBSimPlant.telemetry`.
- **Failures**: ``set_faults(faults)`` writes the scales into the copy's
  failure properties; JSBSim applies them (net thrust, elevator aerodynamics, the
  whole static Cm_alpha about the cg, Cm_q). The achieved thrust reported is the net
  thrust on the airframe. The c172p's pitch channel is a static chain (summer and
  aerosurface_scale, no actuator component), so the surface is where the written
  command puts it; a stuck elevator, an extra rate limit and a surface offset act
  on that command, once per control step. ``cl_alpha_scale`` scales the lift's
  variation with alpha (an added lift function); mass and Iyy change through
  point masses of the copy placed at the cg when the fault starts (Iyy: a pair
  at cg -/+ :data:`IYY_LEVER_IN` along x and minus twice their weight at the cg,
  so mass and cg stay; Izz changes by as much).
- **Atmosphere**: JSBSim's own. Steady wind -> ``atmosphere/wind-{north,east,down}-fps``
  (the headwind against the trimmed heading); 1-cosine gusts -> ``atmosphere/cosine-gust/*``
  in the body frame (rise = decay = length / 2, no steady part); Dryden turbulence ->
  ``atmosphere/turb-type`` 4 (Tustin form of MIL-F-8785C, Yeager 1998) with
  ``turbulence/milspec/severity`` and ``windspeed_at_20ft_AGL-fps`` of the intensity, and
  ``atmosphere/randomseed`` from the run's seed. The body wind logged is
  ``velocities/{u,w}-fps`` minus ``velocities/{u,w}-aero-fps``.

Every property the adapter touches is in :data:`PROPERTIES`, checked against
the FDM's catalog when an instance is built.
"""
from __future__ import annotations

import math
import os
import tempfile
import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

os.environ["JSBSIM_DEBUG"] = "0"  # read when an FGFDMExec is built: no banner, no load/trim log
import jsbsim  # noqa: E402

from .aircraft import AircraftData  # noqa: E402
from .jsbsim_failures import (  # noqa: E402
    ALPHADOT_SWITCH,
    CM_ALPHA_ARM,
    FAILURE_PROPERTIES,
    failure_copy,
    pointmass_index,
)
from .failures import HEALTHY, PlantFaults  # noqa: E402
from .plant import Envelope, PlantError, StepResult  # noqa: E402
from .wind import JSBSIM_SEVERITY, KT_TO_FPS, W20_KT, AtmosphereSpec  # noqa: E402
from .states import Controls, LongitudinalState, Observation  # noqa: E402
from .trim import TrimError, TrimPoint  # noqa: E402

if TYPE_CHECKING:
    import numpy as np

ROOT_DIR = Path(jsbsim.get_default_root_dir())
#: JSBSim aircraft the adapter knows (elevator chain, single engine, failure edits checked)
SUPPORTED_MODELS = ("c172p", "c182")
DEFAULT_MODEL = "c172p"

#: every JSBSim property the adapter reads or writes, by role
PROPERTIES: dict[str, str] = {
    # longitudinal state and accelerations (reads)
    "U": "velocities/u-fps", "W": "velocities/w-fps", "Q": "velocities/q-rad_sec",
    "theta": "attitude/theta-rad", "Udot": "accelerations/udot-ft_sec2", "Wdot": "accelerations/wdot-ft_sec2",
    "Qdot": "accelerations/qdot-rad_sec2",
    # lateral state (reads)
    "V": "velocities/v-fps", "P": "velocities/p-rad_sec", "R": "velocities/r-rad_sec",
    "phi": "attitude/phi-rad", "psi": "attitude/psi-rad", "beta": "aero/beta-rad",
    "altitude": "position/h-sl-ft", "lat": "position/lat-geod-rad", "lon": "position/long-gc-rad",
    # achieved controls (reads)
    "elevator_pos": "fcs/elevator-pos-rad", "thrust": "propulsion/engine/thrust-lbs",
    # commands (writes)
    "elevator_cmd": "fcs/elevator-cmd-norm", "pitch_trim": "fcs/pitch-trim-cmd-norm",
    "throttle_cmd": "fcs/throttle-cmd-norm", "aileron_cmd": "fcs/aileron-cmd-norm",
    "rudder_cmd": "fcs/rudder-cmd-norm", "engine_running": "propulsion/set-running",
    "do_trim": "simulation/do_simple_trim",
    # initial conditions (writes)
    "ic_h": "ic/h-sl-ft", "ic_lat": "ic/lat-geod-rad", "ic_lon": "ic/long-gc-rad",
    "ic_vt": "ic/vt-fps", "ic_gamma": "ic/gamma-deg",
    "ic_u": "ic/u-fps", "ic_v": "ic/v-fps", "ic_w": "ic/w-fps",
    "ic_p": "ic/p-rad_sec", "ic_q": "ic/q-rad_sec", "ic_r": "ic/r-rad_sec",
    "ic_phi": "ic/phi-rad", "ic_theta": "ic/theta-rad", "ic_psi": "ic/psi-true-rad",
    # failures and switches of the generated copy (writes), and what measuring Cm_alpha's arm part reads
    **{kind: prop for kind, prop in FAILURE_PROPERTIES.items()},
    "cm_alpha_arm": CM_ALPHA_ARM, "alphadot_switch": ALPHADOT_SWITCH,
    "m_aero": "moments/m-aero-lbsft", "qbar": "aero/qbar-psf", "area": "metrics/Sw-sqft", "chord": "metrics/cbarw-ft",
    # atmosphere (writes) and the air-relative velocities (reads)
    "wind_north": "atmosphere/wind-north-fps", "wind_east": "atmosphere/wind-east-fps",
    "wind_down": "atmosphere/wind-down-fps", "turb_type": "atmosphere/turb-type",
    "turb_severity": "atmosphere/turbulence/milspec/severity",
    "turb_w20": "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps", "turb_seed": "atmosphere/randomseed",
    "gust_startup": "atmosphere/cosine-gust/startup-duration-sec",
    "gust_steady": "atmosphere/cosine-gust/steady-duration-sec",
    "gust_end": "atmosphere/cosine-gust/end-duration-sec", "gust_magnitude": "atmosphere/cosine-gust/magnitude-ft_sec",
    "gust_frame": "atmosphere/cosine-gust/frame", "gust_x": "atmosphere/cosine-gust/X-velocity-ft_sec",
    "gust_y": "atmosphere/cosine-gust/Y-velocity-ft_sec", "gust_z": "atmosphere/cosine-gust/Z-velocity-ft_sec",
    "gust_start": "atmosphere/cosine-gust/start",
    "U_aero": "velocities/u-aero-fps", "W_aero": "velocities/w-aero-fps",
    # mass properties (reads), for the mass and inertia faults
    "weight": "inertia/weight-lbs", "iyy": "inertia/iyy-slugs_ft2",
    "cg_x": "inertia/cg-x-in", "cg_y": "inertia/cg-y-in", "cg_z": "inertia/cg-z-in",
}
IYY_LEVER_IN = 120.0  # lever of the point-mass pair that changes Iyy, in
TURB_TYPE_TUSTIN = 4  # FGWinds ttTustin: Dryden spectrum, MIL-F-8785C parameters
GUST_FRAME_BODY = 1  # FGWinds gfBody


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

# TrimPoint -> (requested airspeed, altitude): lets reset re-trim at exactly the trim's condition
_TRIM_CONDITIONS: "weakref.WeakKeyDictionary[TrimPoint, tuple[float, float]]" = weakref.WeakKeyDictionary()
# (model, altitude) -> ThrustMap, built once per process
_THRUST_MAPS: dict[tuple[str, float], "ThrustMap"] = {}
# (model, airspeed, altitude) -> the cg-arm part of Cm_alpha at that trim, per rad
_CM_ALPHA_ARMS: dict[tuple[str, float, float], float] = {}


# -- JSBSim's log -------------------------------------------------------------------
class _CapturedLog(jsbsim.FGLogger):
    """Keeps JSBSim's log records (it prints some, e.g. trim failures, even at debug level 0)."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list[str] = []
        self.count = 0  # records seen so far
        self._parts: list[str] = []

    def set_level(self, level) -> None:
        self._parts = []

    def file_location(self, filename: str, line: int) -> None:
        pass

    def message(self, message: str) -> None:
        self._parts.append(message)

    def format(self, format) -> None:
        pass

    def flush(self) -> None:
        text = "".join(self._parts).strip()
        self._parts = []
        if text:
            self.records = self.records[-19:] + [text]
            self.count += 1

    def since(self, count: int) -> str:
        """The records logged after ``count`` records had been seen, joined (at most the last 20)."""
        new = self.records[len(self.records) - min(self.count - count, len(self.records)):]
        return "; ".join(new)


_LOG = _CapturedLog()


def _silence() -> None:
    """Route JSBSim's log of this thread into :data:`_LOG`, unless the application set its own logger.

    Done once per thread rather than per call: swapping loggers costs about 6 us.
    """
    current = jsbsim.get_logger()
    if current is not _LOG and type(current) is jsbsim.DefaultLogger:
        jsbsim.set_logger(_LOG)


# -- elevator chain --------------------------------------------------------------
@dataclass(frozen=True)
class ElevatorChain:
    """The definition's pitch channel: ``rad = gain * deg_per_unit * clip(cmd + trim, -1, 1)``,
    with ``deg_per_unit`` = ``deg_max`` above zero and ``-deg_min`` below (a zero-centred
    ``aerosurface_scale``)."""

    gain: float  # rad per deg (c172p: 0.01745)
    deg_min: float  # surface range at norm -1 (c172p: -28, trailing edge up)
    deg_max: float  # surface range at norm +1 (c172p: +23, trailing edge down)

    @cached_property
    def rad_min(self) -> float:
        return self.gain * self.deg_min

    @cached_property
    def rad_max(self) -> float:
        return self.gain * self.deg_max

    def norm(self, elevator_rad: float) -> float:
        """The summed normalised command giving this surface deflection (clipped to the travel)."""
        if elevator_rad >= 0.0:
            return min(elevator_rad / self.rad_max, 1.0)
        return max(elevator_rad / -self.rad_min, -1.0)

    @classmethod
    def from_definition(cls, xml_path: Path, model: str) -> "ElevatorChain":
        """Read the chain from the aircraft XML, checking it has the expected form."""
        root = ET.parse(xml_path).getroot()
        comps = {(c.findtext("output") or "").strip() or f"fcs/{_prop_name(c.get('name', ''))}": c
                 for c in root.iter() if c.tag in ("summer", "aerosurface_scale")}
        surface = comps.get(PROPERTIES["elevator_pos"])
        where = f"JSBSim aircraft {model!r}"
        if surface is None or surface.tag != "aerosurface_scale":
            raise PlantError(f"{where}: no aerosurface_scale writing {PROPERTIES['elevator_pos']}")
        summer = comps.get((surface.findtext("input") or "").strip())
        inputs = {(i.text or "").strip() for i in summer.findall("input")} if summer is not None else set()
        if summer is None or summer.tag != "summer" or inputs != {PROPERTIES["elevator_cmd"], PROPERTIES["pitch_trim"]}:
            raise PlantError(f"{where}: elevator surface is not fed by a summer of "
                             f"{PROPERTIES['elevator_cmd']} and {PROPERTIES['pitch_trim']}")
        if surface.find("domain") is not None or surface.get("zero_centered", "true").lower() != "true":
            raise PlantError(f"{where}: elevator aerosurface_scale has an unsupported domain")
        return cls(float(surface.findtext("gain", "1")), float(surface.findtext("range/min")),
                   float(surface.findtext("range/max")))


def _prop_name(component_name: str) -> str:
    """JSBSim's default output property of an FCS component: lower case, spaces to dashes."""
    return component_name.strip().lower().replace(" ", "-")


# -- thrust map ------------------------------------------------------------------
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
        self._rows = [[inv[j][k] for j in range(len(speeds))] for k in range(n)]  # rows[k_thrust][j_speed]
        self.U0, self.dU = speeds[0], speeds[1] - speeds[0]
        self._nk, self._nj = n, len(speeds)

    def thrust_at(self, throttle: float, U: float) -> float:
        """Steady thrust (lbf) by bilinear interpolation of the forward map."""
        j, fj = _cell(U, self.U0, self.dU, self._nj)
        i, fi = _cell(throttle, self.throttles[0], self.throttles[1] - self.throttles[0], len(self.throttles))
        a = self.thrust[j][i] + fi * (self.thrust[j][i + 1] - self.thrust[j][i])
        b = self.thrust[j + 1][i] + fi * (self.thrust[j + 1][i + 1] - self.thrust[j + 1][i])
        return a + fj * (b - a)

    def max_thrust(self, U: float) -> float:
        j, fj = _cell(U, self.U0, self.dU, self._nj)
        return max(self.thrust[j]) * (1 - fj) + max(self.thrust[j + 1]) * fj

    def throttle(self, thrust: float, U: float) -> float:
        """Throttle (0..1) whose steady thrust at forward airspeed U is ``thrust`` (saturating)."""
        x = (U - self.U0) / self.dU
        j = 0 if x < 0.0 else min(int(x), self._nj - 2)
        fj = min(max(x - j, 0.0), 1.0)
        y = (thrust - self.T0) / self.dT
        k = 0 if y < 0.0 else min(int(y), self._nk - 2)
        fk = min(max(y - k, 0.0), 1.0)
        r0, r1 = self._rows[k], self._rows[k + 1]
        a = r0[j] + fj * (r0[j + 1] - r0[j])
        b = r1[j] + fj * (r1[j + 1] - r1[j])
        return a + fk * (b - a)

    @classmethod
    def build(cls, fdm: "jsbsim.FGFDMExec", altitude_ft: float, s: JSBSimSettings = SETTINGS) -> "ThrustMap":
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


# -- lateral hold ------------------------------------------------------------------
class LateralHold:
    """Wings level, no sideslip: feedback about the trim's bank and sideslip, updated each control step.

    aileron = aileron_trim - k_phi e - k_phi_integral int(e) - k_p p,  e = phi - phi_trim;
    rudder  = rudder_trim  - k_beta (beta - beta_trim) + k_r r.
    (c172p signs: positive aileron rolls right, positive rudder yaws left.)
    """

    __slots__ = ("ail0", "rud0", "phi0", "beta0", "k_phi", "k_i", "k_p", "k_beta", "k_r", "integral",
                 "aileron", "rudder")

    def __init__(self, aileron_trim: float, rudder_trim: float, phi_trim: float, beta_trim: float,
                 s: JSBSimSettings = SETTINGS) -> None:
        self.ail0, self.rud0, self.phi0, self.beta0 = aileron_trim, rudder_trim, phi_trim, beta_trim
        self.k_phi, self.k_i, self.k_p, self.k_beta, self.k_r = s.k_phi, s.k_phi_integral, s.k_p, s.k_beta, s.k_r
        self.integral = 0.0
        self.aileron, self.rudder = aileron_trim, rudder_trim

    def command(self, phi: float, p: float, beta: float, r: float, dt: float) -> tuple[float, float]:
        e = phi - self.phi0
        self.integral += e * dt
        a = self.ail0 - self.k_phi * e - self.k_i * self.integral - self.k_p * p
        d = self.rud0 - self.k_beta * (beta - self.beta0) + self.k_r * r
        self.aileron = -1.0 if a < -1.0 else 1.0 if a > 1.0 else a
        self.rudder = -1.0 if d < -1.0 else 1.0 if d > 1.0 else d
        return self.aileron, self.rudder


def load_fdm(model: str, aircraft_dir: Path, dt_s: float, properties: dict[str, str] | None = None
             ) -> "jsbsim.FGFDMExec":
    """A silent FDM of ``aircraft_dir/<model>/<model>.xml`` (installed engines and systems), at step
    ``dt_s``; raises :class:`PlantError` if it does not load or lacks one of ``properties``
    (default :data:`PROPERTIES`)."""
    _silence()
    seen = _LOG.count
    fdm = jsbsim.FGFDMExec(None)
    fdm.disable_output()
    ok = fdm.load_model_with_paths(model, str(aircraft_dir), str(ROOT_DIR / "engine"), str(ROOT_DIR / "systems"),
                                   True)
    if not ok:
        raise PlantError(f"JSBSim could not load aircraft {model!r}: {_LOG.since(seen) or 'no reason given'}")
    catalog = {entry.split(" ")[0] for entry in fdm.get_property_catalog()}
    missing = [p for p in (properties or PROPERTIES).values() if p not in catalog]
    if missing:
        raise PlantError(f"JSBSim aircraft {model!r} lacks propert{'y' if len(missing) == 1 else 'ies'} "
                         f"{', '.join(missing)}")
    fdm.set_dt(dt_s)
    return fdm


def trim_fdm(fdm: "jsbsim.FGFDMExec", airspeed_fps: float, altitude_ft: float, model: str = "") -> None:
    """JSBSim's full trim, level flight at a true airspeed, engine running; raises :class:`TrimError`
    with JSBSim's own reason."""
    p = PROPERTIES
    fdm[p["ic_h"]] = altitude_ft
    fdm[p["ic_vt"]] = airspeed_fps
    fdm[p["ic_gamma"]] = 0.0
    fdm.run_ic()
    fdm[p["engine_running"]] = -1
    seen = _LOG.count
    try:
        fdm[p["do_trim"]] = 1  # full trim: longitudinal trim alone lets the c172p roll off
    except jsbsim.BaseError as exc:
        log = _LOG.since(seen)
        raise TrimError(f"JSBSim trim of {model or 'the aircraft'} at {airspeed_fps:g} ft/s, {altitude_ft:g} ft: "
                        f"JSBSim found no trim ({exc}{': ' + log if log else ''})") from None


class _Stopped(Exception):
    """JSBSim's run() returned False."""


# -- the plant ------------------------------------------------------------------------
class JSBSimPlant:
    """JSBSim flight dynamics behind :class:`~aircraft_models.plant.Plant`.

    ``control_dt_s`` is the step the FDM grid is first aligned to; a ``step`` with
    another ``dt`` realigns it.
    """

    name = "jsbsim"

    def __init__(self, model: str = DEFAULT_MODEL, envelope: Envelope | None = None,
                 control_dt_s: float = 0.01, settings: JSBSimSettings = SETTINGS) -> None:
        if model not in SUPPORTED_MODELS:
            raise PlantError(f"unknown JSBSim aircraft {model!r}; supported: {', '.join(SUPPORTED_MODELS)}")
        if not (ROOT_DIR / "aircraft" / model / f"{model}.xml").is_file():
            raise PlantError(f"JSBSim aircraft {model!r} is not installed under {ROOT_DIR / 'aircraft'}")
        self.model = model
        self.envelope = envelope or Envelope()
        self.settings = settings
        self._sandbox = tempfile.TemporaryDirectory(prefix=f"jsbsim-{model}-")
        self._aircraft_dir = failure_copy(ROOT_DIR, model, Path(self._sandbox.name))
        self.chain = ElevatorChain.from_definition(self._aircraft_dir / model / f"{model}.xml", model)
        self.faults = HEALTHY
        self._atmosphere: AtmosphereSpec | None = None
        self._pointmass = pointmass_index(self._aircraft_dir, model)
        self._fdm: jsbsim.FGFDMExec | None = None
        self._map: ThrustMap | None = None
        self._hold: LateralHold | None = None
        self._set_substeps(control_dt_s)

    @classmethod
    def for_model(cls, aircraft: AircraftData, **kwargs) -> "JSBSimPlant":
        """The JSBSim model an aircraft data file names (``jsbsim_model``), else c172p."""
        return cls(getattr(aircraft, "jsbsim_model", None) or DEFAULT_MODEL, **kwargs)

    # -- FDM instances ----------------------------------------------------------------
    def _new_fdm(self) -> "jsbsim.FGFDMExec":
        """A fresh instance of the sandboxed copy, its properties checked against the catalog."""
        if self._sandbox is None:
            raise PlantError("JSBSim plant used after close()")
        return load_fdm(self.model, self._aircraft_dir, self._h)

    def thrust_map(self, altitude_ft: float) -> ThrustMap:
        key = (self.model, float(altitude_ft))
        if key not in _THRUST_MAPS:
            _THRUST_MAPS[key] = ThrustMap.build(self._new_fdm(), altitude_ft, self.settings)
        return _THRUST_MAPS[key]

    def cm_alpha_arm(self, airspeed_fps: float, altitude_ft: float) -> float:
        """The part of the static Cm_alpha (about the cg, per rad) not in the definition's Cm_alpha function:
        the aerodynamic forces acting at the reference point, away from the cg (c172p: -0.136).

        Measured at the trim by two evaluations at alpha -/+ 0.01 rad, alpha-dot terms and the
        Cm_alpha function switched off; ``cm_alpha_true`` scales it with the function.
        """
        key = (self.model, float(airspeed_fps), float(altitude_ft))
        if key not in _CM_ALPHA_ARMS:
            fdm, p = self._trimmed(airspeed_fps, altitude_ft), PROPERTIES
            fdm[p["alphadot_switch"]], fdm[p["cm_alpha_scale"]] = 0.0, 0.0
            alpha, V, cm = math.atan2(fdm[p["W"]], fdm[p["U"]]), airspeed_fps, []
            fdm[p["ic_theta"]] = fdm[p["theta"]]
            for da in (-0.01, 0.01):
                fdm[p["ic_u"]], fdm[p["ic_w"]] = V * math.cos(alpha + da), V * math.sin(alpha + da)
                fdm.run_ic()
                cm.append(fdm[p["m_aero"]] / (fdm[p["qbar"]] * fdm[p["area"]] * fdm[p["chord"]]))
            _CM_ALPHA_ARMS[key] = (cm[1] - cm[0]) / 0.02
        return _CM_ALPHA_ARMS[key]

    def _set_substeps(self, dt: float) -> None:
        if not (dt > 0 and math.isfinite(dt)):
            raise PlantError(f"control step must be positive, got {dt!r}")
        self._dt = dt
        self._n = max(1, math.ceil(dt * self.settings.fdm_rate_hz - 1e-9))
        self._h = dt / self._n
        self._substeps = range(self._n)
        if self._fdm is not None:
            self._fdm.set_dt(self._h)

    # -- trim -------------------------------------------------------------------------
    def _trimmed(self, airspeed_fps: float, altitude_ft: float) -> "jsbsim.FGFDMExec":
        if not (airspeed_fps > 0 and math.isfinite(airspeed_fps) and math.isfinite(altitude_ft)):
            raise TrimError(f"JSBSim trim of {self.model} at {airspeed_fps:g} ft/s, {altitude_ft:g} ft: "
                            "airspeed must be positive and finite")
        fdm = self._new_fdm()
        trim_fdm(fdm, airspeed_fps, altitude_ft, self.model)
        return fdm

    def trim(self, airspeed_fps: float, altitude_ft: float) -> TrimPoint:
        fdm = self._trimmed(airspeed_fps, altitude_ft)
        tp = self._trim_point(fdm, altitude_ft)
        _TRIM_CONDITIONS[tp] = (float(airspeed_fps), float(altitude_ft))
        return tp

    def _trim_point(self, fdm: "jsbsim.FGFDMExec", altitude_ft: float) -> TrimPoint:
        p = PROPERTIES
        state = LongitudinalState(fdm[p["U"]], fdm[p["W"]], fdm[p["Q"]], fdm[p["theta"]])
        residual = max(abs(fdm[p["Udot"]]), abs(fdm[p["Wdot"]]), abs(fdm[p["Qdot"]]))
        return TrimPoint(state, Controls(fdm[p["elevator_pos"]], fdm[p["thrust"]]), float(altitude_ft), residual)

    # -- run ---------------------------------------------------------------------------
    def reset(self, trim: TrimPoint, initial: LongitudinalState) -> Observation:
        """A fresh FDM, trimmed at ``trim``'s condition, then moved to ``initial``.

        If ``initial`` equals the trimmed state (within ``reset_match_tol``) the run
        starts from the trimmed FDM untouched. Otherwise U, W, Q and theta are
        written as initial conditions (sideslip, roll, yaw, position kept) and the
        FDM re-initialised; the engine keeps running and is set to its steady
        state at the throttle giving the trim thrust at the new U, and the
        elevator is at the trim deflection. Every run starts healthy (failure
        factors 1), as with the analytic plant.
        """
        V, h = _TRIM_CONDITIONS.get(trim, (trim.airspeed_fps, trim.altitude_ft))
        self._close_fdm()
        fdm = self._trimmed(V, h)
        self._map = self.thrust_map(h)
        p = PROPERTIES
        self._pitch_trim = fdm[p["pitch_trim"]]
        # the map's small error at the trim (about 0.1%) removed, so a held trim holds
        self._throttle_bias = fdm[p["throttle_cmd"]] - self._map.throttle(fdm[p["thrust"]], fdm[p["U"]])
        self._hold = LateralHold(fdm[p["aileron_cmd"]], fdm[p["rudder_cmd"]], fdm[p["phi"]], fdm[p["beta"]],
                                 self.settings)
        now = (fdm[p["U"]], fdm[p["W"]], fdm[p["Q"]], fdm[p["theta"]])
        if max(abs(a - b) for a, b in zip(now, initial)) > self.settings.reset_match_tol:
            self._reinitialise(fdm, LongitudinalState(*map(float, initial)), trim.controls)
        self.faults = HEALTHY  # the fresh copy's values
        self._atmosphere, self._t = None, 0.0
        self._de_prev = trim.controls.elevator  # the last surface command written, rad
        self._weight0, self._iyy0 = fdm[p["weight"]], fdm[p["iyy"]]  # healthy mass properties
        fdm[p["cm_alpha_arm"]] = self.cm_alpha_arm(V, h)  # adds nothing until cm_alpha_true is set
        fdm.set_sim_time(0.0)
        self._fdm = fdm
        self._bind(fdm)
        return self._observe()

    def _reinitialise(self, fdm: "jsbsim.FGFDMExec", x: LongitudinalState, controls: Controls) -> None:
        p = PROPERTIES
        keep = {"ic_h": fdm[p["altitude"]], "ic_lat": fdm[p["lat"]], "ic_lon": fdm[p["lon"]],
                "ic_phi": fdm[p["phi"]], "ic_psi": fdm[p["psi"]], "ic_v": fdm[p["V"]],
                "ic_p": fdm[p["P"]], "ic_r": fdm[p["R"]]}
        for key, value in keep.items():
            fdm[p[key]] = value
        fdm[p["ic_theta"]] = x.theta  # attitude first: body velocities set after it are kept as given
        fdm[p["ic_u"]], fdm[p["ic_w"]], fdm[p["ic_q"]] = x.U, x.W, x.Q
        fdm[p["elevator_cmd"]] = self.chain.norm(controls.elevator) - self._pitch_trim
        fdm[p["throttle_cmd"]] = self._throttle_for(controls.thrust, x.U)
        fdm.run_ic()
        fdm.get_propulsion().get_steady_state()
        fdm.run_ic()
        got = (fdm[p["U"]], fdm[p["W"]], fdm[p["Q"]], fdm[p["theta"]])
        if max(abs(a - b) for a, b in zip(got, x)) > 1e-6:
            raise PlantError(f"JSBSim did not take the initial state {tuple(x)}: got {got}")

    def _bind(self, fdm: "jsbsim.FGFDMExec") -> None:
        """Cached property nodes for the hot loop."""
        pm = fdm.get_property_manager()
        node = {role: pm.get_node(name) for role, name in PROPERTIES.items()}
        g = {role: n.get_double_value for role, n in node.items()}
        self._rU, self._rW, self._rQ, self._rth = g["U"], g["W"], g["Q"], g["theta"]
        self._rUdot, self._rQdot, self._rde, self._rT = g["Udot"], g["Qdot"], g["elevator_pos"], g["thrust"]
        self._rphi, self._rP, self._rbeta, self._rR = g["phi"], g["P"], g["beta"], g["R"]
        self._r = g
        self._w_elev = node["elevator_cmd"].set_double_value
        self._w_throttle = node["throttle_cmd"].set_double_value
        self._w_ail = node["aileron_cmd"].set_double_value
        self._w_rud = node["rudder_cmd"].set_double_value
        self._throttle = node["throttle_cmd"].get_double_value()

    def _observe(self) -> Observation:
        state = LongitudinalState(self._rU(), self._rW(), self._rQ(), self._rth())
        return Observation(state, self._rUdot(), self._rQdot(),
                           Controls(self._rde(), self._rT() * self.faults.thrust_scale))

    def _throttle_for(self, thrust: float, U: float) -> float:
        th = self._map.throttle(thrust, U) + self._throttle_bias
        return 0.0 if th < 0.0 else 1.0 if th > 1.0 else th

    def step(self, command: Controls, dt: float) -> StepResult:
        fdm = self._fdm
        if fdm is None:
            raise PlantError("JSBSim plant stepped before reset()")
        if dt != self._dt:
            self._set_substeps(dt)
        # hot path: cached node accessors, no dictionary look-ups
        de = command.elevator
        f = self.faults
        if f is not HEALTHY:
            de = self._faulty_elevator(de, dt)
        else:
            self._de_prev = de
        if self._atmosphere is not None:
            self._atmosphere_step()
        self._t += dt
        self._w_elev(self.chain.norm(de) - self._pitch_trim)
        self._throttle = th = self._throttle_for(command.thrust, self._rU())
        self._w_throttle(th)
        ail, rud = self._hold.command(self._rphi(), self._rP(), self._rbeta(), self._rR(), dt)
        self._w_ail(ail)
        self._w_rud(rud)
        run = fdm.run
        try:
            for _ in self._substeps:
                if not run():  # False when JSBSim ends the simulation
                    raise _Stopped
        except _Stopped:
            raise PlantError(f"JSBSim stopped the simulation at t = {fdm.get_sim_time():.3f} s") from None
        except Exception as exc:  # the binding raises jsbsim.BaseError and plain RuntimeErrors
            raise PlantError(f"JSBSim raised at t = {fdm.get_sim_time():.3f} s: {type(exc).__name__}: {exc}") from None
        obs = self._observe()
        reason = self.envelope.violation(obs.state)
        return StepResult(obs, True, reason) if reason else StepResult(obs)

    def set_faults(self, faults: PlantFaults) -> None:
        if self._fdm is None:
            raise PlantError("set_faults before reset(): a run starts healthy, failures act during it")
        for name, prop in FAILURE_PROPERTIES.items():
            value = float(getattr(faults, name))
            if not math.isfinite(value):
                raise ValueError(f"failure factor {name} must be finite, got {value!r}")
            self._fdm[prop] = value
        if (faults.mass_scale, faults.iyy_scale) != (self.faults.mass_scale, self.faults.iyy_scale):
            self._set_masses(faults.mass_scale, faults.iyy_scale)
        if faults.elevator_stuck and not self.faults.elevator_stuck:
            self._stuck_at = (faults.elevator_stuck_rad if faults.elevator_stuck_rad is not None
                              else self._rde() - self.faults.elevator_offset_rad)
        self.faults = faults

    def _set_masses(self, mass_scale: float, iyy_scale: float) -> None:
        """Weigh and place the copy's failure point masses (see the module docstring)."""
        fdm, p = self._fdm, PROPERTIES
        cg = (fdm[p["cg_x"]], fdm[p["cg_y"]], fdm[p["cg_z"]])
        w_iyy = (iyy_scale - 1.0) * self._iyy0 * self._weight0 / fdm["inertia/mass-slugs"] / \
            (2.0 * (IYY_LEVER_IN / 12.0) ** 2)  # lbf each: 2 (w/g) d^2 = (scale - 1) Iyy
        for i, (weight, dx) in enumerate((((mass_scale - 1.0) * self._weight0, 0.0), (w_iyy, IYY_LEVER_IN),
                                          (w_iyy, -IYY_LEVER_IN), (-2.0 * w_iyy, 0.0))):
            n = self._pointmass + i
            sfx = f"[{n}]" if n else ""
            fdm[f"inertia/pointmass-weight-lbs{sfx}"] = weight
            for axis, value in zip("XYZ", (cg[0] + dx, cg[1], cg[2])):
                fdm[f"inertia/pointmass-location-{axis}-inches{sfx}"] = value

    def _faulty_elevator(self, de: float, dt: float) -> float:
        """The surface command under the elevator faults: stuck, extra rate limit, offset (rad)."""
        f = self.faults
        if f.elevator_stuck:
            de = self._stuck_at
        elif f.elevator_rate_limit_rad_s < math.inf:
            step = f.elevator_rate_limit_rad_s * dt
            de = min(max(de, self._de_prev - step), self._de_prev + step)
        self._de_prev = de
        return de + f.elevator_offset_rad

    def set_atmosphere(self, spec: AtmosphereSpec, airspeed_fps: float, altitude_ft: float, dt_s: float,
                       seed: "np.random.SeedSequence") -> None:
        if self._fdm is None:
            raise PlantError("set_atmosphere before reset()")
        if not spec.active:
            return
        gusts = sorted(spec.gusts, key=lambda g: g.time_s)
        for a, b in zip(gusts, gusts[1:]):
            if b.time_s < a.time_s + a.length_s:
                raise PlantError(f"JSBSim flies one 1-cosine gust at a time: the gust at {b.time_s} s starts "
                                 f"before the one at {a.time_s} s ends")
        t = spec.turbulence
        if t is not None and t.intensity is None:
            raise PlantError("JSBSim's turbulence takes an intensity (light, moderate, severe), "
                             "not explicit sigma_*/L_* parameters")
        fdm, p = self._fdm, PROPERTIES
        if spec.wind is not None:
            psi = fdm[p["psi"]]
            fdm[p["wind_north"]] = -spec.wind.headwind_fps * math.cos(psi)
            fdm[p["wind_east"]] = -spec.wind.headwind_fps * math.sin(psi)
            fdm[p["wind_down"]] = -spec.wind.vertical_fps
        if t is not None:
            fdm[p["turb_seed"]] = int(seed.generate_state(1)[0] & 0x7FFFFFFF)
            fdm[p["turb_w20"]] = W20_KT[t.intensity] * KT_TO_FPS
            fdm[p["turb_severity"]] = JSBSIM_SEVERITY[t.intensity]
        self._atmosphere = spec
        self._gusts = gusts
        self._turb_on = False

    def _atmosphere_step(self) -> None:
        """Start the gusts and the turbulence that fall due at the start of this step."""
        fdm, p, t = self._fdm, PROPERTIES, self._t
        spec = self._atmosphere
        if spec.turbulence is not None and not self._turb_on and t + 1e-9 >= spec.turbulence.after_s:
            fdm[p["turb_type"]] = TURB_TYPE_TUSTIN
            self._turb_on = True
        if self._gusts and t + 1e-9 >= self._gusts[0].time_s:
            g = self._gusts.pop(0)
            half = 0.5 * g.length_s
            mag = math.hypot(g.u_fps, g.w_fps)
            for key, value in (("gust_startup", half), ("gust_steady", 0.0), ("gust_end", half),
                               ("gust_magnitude", mag), ("gust_frame", GUST_FRAME_BODY), ("gust_x", g.u_fps),
                               ("gust_y", 0.0), ("gust_z", g.w_fps)):
                fdm[p[key]] = value
            if mag > 0:
                fdm[p["gust_start"]] = 1

    def wind_body(self) -> tuple[float, float]:
        r = self._r
        return r["U"]() - r["U_aero"](), r["W"]() - r["W_aero"]()

    def telemetry(self) -> dict[str, float]:
        if self._fdm is None:
            return {}
        r, hold = self._r, self._hold
        return {"phi_deg": math.degrees(r["phi"]()), "beta_deg": math.degrees(r["beta"]()),
                "aileron_cmd": hold.aileron, "rudder_cmd": hold.rudder, "throttle": self._throttle,
                "altitude_ft": r["altitude"]()}

    def _close_fdm(self) -> None:
        self._fdm = None
        self._r = {}

    def close(self) -> None:
        self._close_fdm()
        if self._sandbox is not None:
            self._sandbox.cleanup()
            self._sandbox = None
