"""JSBSim as a plant: the c172p (or c182) flown through the same interface as the analytic plant.

One FDM instance per run, silent, loaded from a sandboxed copy of the aircraft
definition that carries the failure properties (:mod:`.failures`). The plants of one process
share that copy while the installed definition is unchanged (:class:`_SharedCopy`: writing and
removing a copy for each plant took about as long as flying a 45 s campaign sample), and the FDM
a :meth:`JSBSimPlant.trim` trimmed, never flown, starts the next run at that condition
(:data:`_PRISTINE`).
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

:meth:`JSBSimPlant.step` is the plant's own step; :mod:`harness.loop.jsbloop` flies the closed loop
around the same FDM with the same kernels (pitch chain, thrust map, lateral hold, elevator faults)
and one compiled call per control step.
"""
from __future__ import annotations

import atexit
import functools
import math
import os
import shutil
import tempfile
import weakref
from pathlib import Path

import numpy as np

from ..aircraft import AircraftData
from ..cache import cached_json, files_hash, source_hash
from ..constants import KT_TO_FPS
from ..failures import HEALTHY, PlantFaults
from ..plant import Envelope, PlantError, StepResult
from ..states import Controls, LongitudinalState, Observation
from ..trim import TrimError, TrimPoint
from ..wind import JSBSIM_SEVERITY, W20_KT, AtmosphereSpec
from . import compiled as view
from . import native
from .elevator import ElevatorChain, faulty_elevator_kernel
from .failures import FAILURE_PROPERTIES, failure_copy, pointmass_index
from .fdm import ROOT_DIR, load_fdm, trim_fdm
from .lateral import LateralHold
from .log import jsbsim
from .properties import DEFAULT_MODEL, GUST_FRAME_BODY, IYY_LEVER_IN, PROPERTIES, TURB_TYPE_TUSTIN
from .settings import JSBSimSettings, load_jsbsim_data
from .thrust import ThrustMap

__all__ = ["JSBSimPlant"]

# TrimPoint -> (requested airspeed, altitude): lets reset re-trim at exactly the trim's condition
_TRIM_CONDITIONS: "weakref.WeakKeyDictionary[TrimPoint, tuple[float, float]]" = weakref.WeakKeyDictionary()
# (model, altitude) -> ThrustMap, built once per process
_THRUST_MAPS: dict[tuple[str, float], "ThrustMap"] = {}
# (model, airspeed, altitude) -> the cg-arm part of Cm_alpha at that trim, per rad
_CM_ALPHA_ARMS: dict[tuple[str, float, float], float] = {}
# (copy's key, property table, FDM step, airspeed, altitude) -> a trimmed FDM only read since its trim
# (JSBSimPlant.trim), which JSBSimPlant.reset takes instead of loading and trimming a fresh one: the same FDM,
# since a trim at one condition is bit-identical. A few conditions only (a campaign dispersing the trim: the latest).
_PRISTINE: dict[tuple, "jsbsim.FGFDMExec"] = {}
_PRISTINE_MAX = 4


def _reached(t, at_s: float):
    """Whether plant time ``t`` (s; a float or an array of them) has reached an onset at ``at_s``, to within
    the drift of a clock accumulated step by step."""
    return t + 1e-9 >= at_s


class _SharedCopy:
    """The failure copy of one installed aircraft definition (:func:`.failures.failure_copy`), shared by the
    plants of a process and removed at its exit by the process that made it (a forked worker reads its
    parent's copy and leaves it). Nothing edits a copy once written (failures act through its properties), so
    plants of the same definition may share it; an installed definition changed on disk (a file's size or
    time) gets a copy of its own (:meth:`get`)."""

    _copies: dict[tuple, "_SharedCopy"] = {}

    def __init__(self, model: str) -> None:
        self.sandbox = Path(tempfile.mkdtemp(prefix=f"jsbsim-{model}-"))
        self.owner = os.getpid()
        atexit.register(self.remove)
        self.model = model
        self.aircraft_dir = failure_copy(ROOT_DIR, model, self.sandbox)
        definition = self.aircraft_dir / model / f"{model}.xml"
        self.chain = ElevatorChain.from_definition(definition, model)
        self.pointmass = pointmass_index(self.aircraft_dir, model)

    @functools.cached_property
    def definition_hash(self) -> str:
        """The content of everything the definition may load (its folder, the installed engines and systems):
        the on-disk cache's key (JSBSimPlant.disk_key), read when a cached value is first looked up."""
        return files_hash([ROOT_DIR / "aircraft" / self.model, ROOT_DIR / "engine", ROOT_DIR / "systems"])

    def remove(self) -> None:
        """Remove the copy, in the process that made it only."""
        if os.getpid() == self.owner:
            shutil.rmtree(self.sandbox, ignore_errors=True)

    @staticmethod
    def key(model: str) -> tuple:
        """What identifies the installed definition: its folder, and every file's name, size and time."""
        src = ROOT_DIR / "aircraft" / model
        files = []
        for root, dirs, names in os.walk(src):
            dirs.sort()
            for name in sorted(names):
                st = os.stat(os.path.join(root, name))
                files.append((os.path.relpath(os.path.join(root, name), src), st.st_size, st.st_mtime_ns))
        return (str(src), tuple(files))

    @classmethod
    def get(cls, model: str) -> tuple[tuple, "_SharedCopy"]:
        """The key and the copy of ``model``'s installed definition, made on first use."""
        key = cls.key(model)
        copy = cls._copies.get(key)
        if copy is None or not copy.aircraft_dir.is_dir():  # made once, or again if the temp dir was cleaned
            # (a copy of a definition since changed stays until exit: a plant made before may still load from it)
            copy = cls._copies[key] = cls(model)
        return key, copy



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
                 control_dt_s: float = 0.01, settings: JSBSimSettings | None = None,
                 fdm_rate_hz: float | None = None) -> None:
        data = load_jsbsim_data(model)  # raises PlantError for a model without a data file
        if not (ROOT_DIR / "aircraft" / model / f"{model}.xml").is_file():
            raise PlantError(f"JSBSim aircraft {model!r} is not installed under {ROOT_DIR / 'aircraft'}")
        self.model = model
        self.envelope = envelope or Envelope.from_data(data.envelope)
        self.settings = settings or data.adapter
        self.fdm_rate_hz = fdm_rate_hz  # None: the nominal rate, rounded up to a whole multiple of the control rate
        self._copy_key, copy = _SharedCopy.get(model)
        self._sandbox: _SharedCopy | None = copy
        self._aircraft_dir = copy.aircraft_dir
        self.chain = copy.chain
        self.faults = HEALTHY
        self._atmosphere: AtmosphereSpec | None = None
        self._pointmass = copy.pointmass
        self._fdm: jsbsim.FGFDMExec | None = None
        self._map: ThrustMap | None = None
        self._hold: LateralHold | None = None
        self._set_substeps(control_dt_s)

    @classmethod
    def for_model(cls, aircraft: AircraftData, **kwargs) -> "JSBSimPlant":
        """The JSBSim model an aircraft data file names (``jsbsim_model``), else c172p."""
        return cls(getattr(aircraft, "jsbsim_model", None) or DEFAULT_MODEL, **kwargs)

    @classmethod
    def model_disk_key(cls, aircraft: AircraftData, **extra: object) -> dict[str, object]:
        """:meth:`disk_key` of the JSBSim model ``aircraft`` names (:meth:`for_model`), the plant closed after."""
        plant = cls.for_model(aircraft)
        try:
            return plant.disk_key(**extra)
        finally:
            plant.close()

    # -- FDM instances ----------------------------------------------------------------
    def _new_fdm(self) -> "jsbsim.FGFDMExec":
        """A fresh instance of the sandboxed copy, its properties checked against the catalog."""
        if self._sandbox is None:
            raise PlantError("JSBSim plant used after close()")
        return load_fdm(self.model, self._aircraft_dir, self._h)

    def disk_key(self, **extra: object) -> dict[str, object]:
        """The on-disk cache's key (:mod:`aircraft_models.cache`) for a value computed from this plant's FDM at
        its default step: JSBSim's version, the installed definition's content, the adapter's settings and
        this package's source, with ``extra`` (the condition, the computing code's own hash)."""
        if self._sandbox is None:
            raise PlantError("JSBSim plant used after close()")
        return {"jsbsim": jsbsim.__version__, "model": self.model, "definition": self._sandbox.definition_hash,
                "settings": self.settings.model_dump(mode="json"), "code": source_hash("aircraft_models/jsbsim"),
                **extra}

    def thrust_map(self, altitude_ft: float) -> ThrustMap:
        """The steady thrust over throttle and airspeed at ``altitude_ft``, built once per model and altitude
        and kept in the user cache (:meth:`disk_key`)."""
        key = (self.model, float(altitude_ft))
        if key not in _THRUST_MAPS:
            def build() -> dict[str, object]:
                m = ThrustMap.build(self._new_fdm(), altitude_ft, self.settings)
                return {"throttles": m.throttles, "speeds": m.speeds, "thrust": m.thrust}

            grid = cached_json("jsbsim-thrust-map", self.disk_key(altitude_ft=float(altitude_ft)), build)
            _THRUST_MAPS[key] = ThrustMap(grid["throttles"], grid["speeds"], grid["thrust"],
                                          self.settings.map_thrust_step_lbf)
        return _THRUST_MAPS[key]

    def cm_alpha_arm(self, airspeed_fps: float, altitude_ft: float) -> float:
        """The part of the static Cm_alpha (about the cg, per rad) not in the definition's Cm_alpha function:
        the aerodynamic forces acting at the reference point, away from the cg (c172p: -0.136).

        Measured at the trim by two evaluations at alpha -/+ 0.01 rad, alpha-dot terms and the
        Cm_alpha function switched off; ``cm_alpha_true`` scales it with the function.
        """
        key = (self.model, float(airspeed_fps), float(altitude_ft))
        if key not in _CM_ALPHA_ARMS:
            fdm, p = self.trimmed_fdm(airspeed_fps, altitude_ft), PROPERTIES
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
        if self.fdm_rate_hz is None:
            n = max(1, math.ceil(dt * self.settings.fdm_rate_hz - 1e-9))
        else:  # the FDM at its own rate: a whole number of FDM steps per control step (zero-order hold)
            n = round(dt * self.fdm_rate_hz)
            if n < 1 or abs(dt * self.fdm_rate_hz - n) > 1e-6 * n:
                raise PlantError(f"FDM rate {self.fdm_rate_hz:g} Hz is not a whole multiple of the control "
                                 f"rate {1 / dt:g} Hz")
        self._dt = dt
        self._n = n
        self._h = dt / self._n
        self._substeps = range(self._n)
        if self._fdm is not None:
            self._fdm.set_dt(self._h)

    # -- trim -------------------------------------------------------------------------
    def trimmed_fdm(self, airspeed_fps: float, altitude_ft: float) -> "jsbsim.FGFDMExec":
        """A fresh FDM in JSBSim's full trim at ``airspeed_fps`` (true, ft/s) and ``altitude_ft``; raises TrimError.

        Parameters
        ----------
        airspeed_fps, altitude_ft : the trim's condition

        Returns
        -------
        the trimmed ``jsbsim.FGFDMExec`` (the caller's, unbound from this plant)
        """
        if not (airspeed_fps > 0 and math.isfinite(airspeed_fps) and math.isfinite(altitude_ft)):
            raise TrimError(f"JSBSim trim of {self.model} at {airspeed_fps:g} ft/s, {altitude_ft:g} ft: "
                            "airspeed must be positive and finite")
        fdm = self._new_fdm()
        trim_fdm(fdm, airspeed_fps, altitude_ft, self.model)
        return fdm

    def trim(self, airspeed_fps: float, altitude_ft: float) -> TrimPoint:
        """JSBSim's own level-flight trim at the condition (:meth:`Plant.trim`)."""
        fdm = self.trimmed_fdm(airspeed_fps, altitude_ft)
        tp = self.trim_point(fdm, altitude_ft)
        _TRIM_CONDITIONS[tp] = (float(airspeed_fps), float(altitude_ft))
        key = self._pristine_key(airspeed_fps, altitude_ft)
        _PRISTINE.pop(key, None)
        while len(_PRISTINE) >= _PRISTINE_MAX:
            _PRISTINE.pop(next(iter(_PRISTINE)))
        _PRISTINE[key] = fdm  # read only: the next reset at this condition flies it
        return tp

    def _pristine_key(self, airspeed_fps: float, altitude_ft: float) -> tuple:
        # the property table too: the FDM was checked against it at load
        return (self._copy_key, hash(tuple(PROPERTIES.items())), self._h, float(airspeed_fps), float(altitude_ft))

    def trim_point(self, fdm: "jsbsim.FGFDMExec", altitude_ft: float) -> TrimPoint:
        """The trim point a trimmed FDM holds (:meth:`trimmed_fdm`), its residual the largest of udot, wdot, qdot.

        Parameters
        ----------
        fdm : a trimmed FDM
        altitude_ft : the trim's altitude

        Returns
        -------
        the :class:`~aircraft_models.trim.TrimPoint`
        """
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
        if self._sandbox is None:
            raise PlantError("JSBSim plant used after close()")
        fdm = _PRISTINE.pop(self._pristine_key(V, h), None)
        if fdm is None:
            fdm = self.trimmed_fdm(V, h)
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
        self._r, self._nodes = g, node
        self._w_elev = node["elevator_cmd"].set_double_value
        self._w_throttle = node["throttle_cmd"].set_double_value
        self._w_ail = node["aileron_cmd"].set_double_value
        self._w_rud = node["rudder_cmd"].set_double_value
        self._throttle = node["throttle_cmd"].get_double_value()
        self._chain_norm, self._map_throttle = self.chain.norm, self._map.throttle

    def _observe(self) -> Observation:
        state = LongitudinalState(self._rU(), self._rW(), self._rQ(), self._rth())
        return Observation(state, self._rUdot(), self._rQdot(),
                           Controls(self._rde(), self._rT() * self.faults.thrust_scale))

    def _throttle_for(self, thrust: float, U: float) -> float:
        th = self._map.throttle(thrust, U) + self._throttle_bias
        return 0.0 if th < 0.0 else 1.0 if th > 1.0 else th

    def step(self, command: Controls, dt: float) -> StepResult:
        """Advance ``dt`` s at the FDM's rate holding the command (:meth:`Plant.step`)."""
        fdm = self._fdm
        if fdm is None:
            raise PlantError("JSBSim plant used after close()" if self._sandbox is None
                             else "JSBSim plant stepped before reset()")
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
        # the writes and reads the step must do, through cached nodes; the commands are then held
        # over the FDM steps of this control step (zero-order hold)
        self._w_elev(self._chain_norm(de) - self._pitch_trim)
        th = self._map_throttle(command.thrust, self._rU()) + self._throttle_bias
        self._throttle = th = 0.0 if th < 0.0 else 1.0 if th > 1.0 else th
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
        """Put the FDM in the fault state ``faults`` (:meth:`Plant.set_faults`)."""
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
        surface, self._de_prev = faulty_elevator_kernel(float(de), self._de_prev, f.elevator_stuck,
                                                        self._stuck_at if f.elevator_stuck else 0.0,
                                                        float(f.elevator_rate_limit_rad_s),
                                                        float(f.elevator_offset_rad), float(dt))
        return surface

    def set_atmosphere(self, spec: AtmosphereSpec, airspeed_fps: float, altitude_ft: float, dt_s: float,
                       seed: np.random.SeedSequence) -> None:
        """Fly the rest of the run in this atmosphere (:meth:`Plant.set_atmosphere`)."""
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
        if spec.turbulence is not None and not self._turb_on and _reached(t, spec.turbulence.after_s):
            fdm[p["turb_type"]] = TURB_TYPE_TUSTIN
            self._turb_on = True
        if self._gusts and _reached(t, self._gusts[0].time_s):
            g = self._gusts.pop(0)
            half = 0.5 * g.length_s
            mag = math.hypot(g.u_fps, g.w_fps)
            for key, value in (("gust_startup", half), ("gust_steady", 0.0), ("gust_end", half),
                               ("gust_magnitude", mag), ("gust_frame", GUST_FRAME_BODY), ("gust_x", g.u_fps),
                               ("gust_y", 0.0), ("gust_z", g.w_fps)):
                fdm[p[key]] = value
            if mag > 0:
                fdm[p["gust_start"]] = 1

    def _next_disturbance(self, t: np.ndarray, k: int) -> int:
        """The first step from ``k`` on (``t``: the plant time at the start of each step) at whose start
        :meth:`_atmosphere_step` starts a gust or the turbulence; ``len(t)`` if none is left."""
        spec, due = self._atmosphere, []
        if spec is not None and spec.turbulence is not None and not self._turb_on:
            due.append(spec.turbulence.after_s)
        if self._gusts:
            due.append(self._gusts[0].time_s)
        hit = np.flatnonzero(_reached(t[k:], min(due))) if due else np.zeros(0, np.int64)
        return k + int(hit[0]) if hit.size else len(t)

    # -- the compiled loop's view --------------------------------------------------------
    def compiled_view(self, dt_s: float) -> view.JSBSimView:
        """The reset plant, in its atmosphere, for a compiled loop at control step ``dt_s``
        (:mod:`aircraft_models.jsbsim.compiled`): its constants and state as arrays, its property nodes
        and FDM steps, and what keeps the plant's own record in step with the loop.

        Parameters
        ----------
        dt_s : the control step, s (the FDM's sub-steps are realigned to it)

        Returns
        -------
        the :class:`~aircraft_models.jsbsim.compiled.JSBSimView`
        """
        if self._fdm is None:
            raise PlantError("compiled_view before reset()")
        if dt_s != self._dt:
            self._set_substeps(dt_s)
        tmap, hold, chain = self._map, self._hold, self.chain
        c = np.zeros(view.C_MAP + tmap.rows.size)
        c[view.C_PITCH_TRIM:view.C_MAP_DU + 1] = (self._pitch_trim, chain.rad_min, chain.rad_max, self._throttle_bias,
                                                  tmap.T0, tmap.dT, tmap.U0, tmap.dU)
        c[view.C_AIL0:view.C_K_R + 1] = hold.gains()
        c[view.C_V_MIN:view.C_Q_MAX + 1] = self.envelope.limits
        c[[view.C_MAP_NK, view.C_MAP_NJ]] = tmap.rows.shape
        c[view.C_MAP:] = tmap.rows.ravel()
        self._fault_constants(c)
        s = np.zeros(view.N_STATE)
        s[[view.S_DE_PREV, view.S_INTEGRAL, view.S_AIL, view.S_RUD, view.S_THROTTLE, view.S_OBS_SCALE]] = (
            self._de_prev, hold.integral, hold.aileron, hold.rudder, self._throttle, self.faults.thrust_scale)
        fdm, nodes = self._fdm, self._nodes
        return view.JSBSimView(c, s, view.reader([self._r[role] for role in view.READS]),
                               view.writer([self._w_elev, self._w_throttle, self._w_ail, self._w_rud]), fdm.run,
                               self._substeps, fdm.get_sim_time,
                               self._disturb if self._atmosphere is not None else None, self._fault_constants,
                               self._adopt, self.envelope, self._next_disturbance,
                               native.pointers(fdm, [nodes[role] for role in view.READS],
                                               [nodes[role] for role in view.WRITES]))

    def _fault_constants(self, c: np.ndarray) -> None:
        """The fault state into a compiled view's constants (its C_* fault slots)."""
        f = self.faults
        c[[view.C_THRUST_SCALE, view.C_STUCK, view.C_STUCK_AT, view.C_RATE_LIMIT, view.C_OFFSET]] = (
            f.thrust_scale, f.elevator_stuck, self._stuck_at if f.elevator_stuck else 0.0, f.elevator_rate_limit_rad_s,
            f.elevator_offset_rad)

    def _disturb(self, t: float) -> None:
        """The gusts and turbulence due at the start of a compiled loop's step at plant time ``t``."""
        self._t = t
        self._atmosphere_step()

    def _adopt(self, s: np.ndarray, k: int) -> None:
        """The commands a compiled loop's state ``s`` holds after its step ``k``, as :meth:`step` would leave them."""
        self._de_prev, self._throttle = float(s[view.S_DE_PREV]), float(s[view.S_THROTTLE])
        self._hold.integral, self._hold.aileron, self._hold.rudder = (float(s[view.S_INTEGRAL]), float(s[view.S_AIL]),
                                                                      float(s[view.S_RUD]))
        self._t = k * self._dt

    def wind_body(self) -> tuple[float, float]:
        """The body-axis wind (u, w), ft/s, over the last step."""
        r = self._r
        return r["U"]() - r["U_aero"](), r["W"]() - r["W_aero"]()

    def telemetry(self) -> dict[str, float]:
        """Bank and sideslip angles (deg), the lateral commands, the throttle and the altitude after the last step."""
        if self._fdm is None:
            return {}
        r, hold = self._r, self._hold
        return {"phi_deg": math.degrees(r["phi"]()), "beta_deg": math.degrees(r["beta"]()),
                "aileron_cmd": hold.aileron, "rudder_cmd": hold.rudder, "throttle": self._throttle,
                "altitude_ft": r["altitude"]()}

    def _close_fdm(self) -> None:
        self._fdm = None
        self._r, self._nodes = {}, {}

    def close(self) -> None:
        """Release the FDM; using the plant afterwards raises PlantError. The aircraft copy, shared by the
        process's plants (:class:`_SharedCopy`), is removed at the process's exit."""
        self._close_fdm()
        self._sandbox = None
