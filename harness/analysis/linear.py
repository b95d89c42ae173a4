"""The closed loop linearised about the trim, or about the state at a time of a flown run, with the
controller's adaptation frozen.

**Plant** (:class:`LinearPlant`): inputs the controllers' commands, elevator (rad) and thrust (lbf);
outputs what a controller senses, :data:`SENSED`: U, W (ft/s), Q (rad/s), theta (rad), the accelerations
Udot (ft/s^2) and Qdot (rad/s^2) and the achieved elevator (rad) and thrust (lbf).

- analytic (:func:`analytic_plant`): the 7 states of the plant (U, W, Q, theta, elevator, elevator rate,
  thrust), Eqs. 1-2 with the elevator servo (Eq. 40) and the engine lag (Eq. 41), by central differences
  of :func:`aircraft_models.analytic.rhs_kernel`; the rate limiter and the travel and thrust limits are
  linear (inactive) for small signals. The rigid-body block is checked against
  :func:`aircraft_models.linearise.analytic_jacobian` (tests/test_margins.py).
- JSBSim (:func:`jsbsim_plant`): JSBSim's own FGLinearization about its trim (or the run's state) for the
  airframe, the longitudinal states Vt, alpha, theta, q kept (altitude and the lateral states held, as
  :mod:`aircraft_models.linearise` does; ``altitude=True`` keeps the altitude: the sweep flies it, and
  the air's density along it moves the c172p's elevator loop by 0.3 dB and 2.5 deg of phase margin
  around its 0.1 rad/s crossover, but below 0.005 rad/s the height mode then crosses the elevator loop
  over again, GM 2.2 dB at 0 rad/s and PM -69 deg at 0.003 rad/s, which are no flight-control margins);
  its B columns of the normalised commands mapped to the
  controllers' units as the adapter maps them (:mod:`aircraft_models.jsbsim.plant`): elevator rad ->
  ``elevator-cmd-norm`` through the pitch chain's slope at the trim deflection; thrust lbf -> throttle
  through the slope of the steady-thrust map's inverse, which the adapter evaluates at the current U, so
  its U slope feeds U back into the throttle (a term of A). FGLinearization solves the engine's steady
  state at every perturbation (its throttle column and its U slope are the steady thrust's, its Rpm0
  state is left unconnected), so its thrust would follow throttle and airspeed at once; the engine and
  propeller lag it (manifold pressure and rpm: on the c172p a second-order response, wn 1.41 rad/s,
  zeta 0.92, 94 deg of lag at 1.5 rad/s). They are measured on the FDM about the operating point
  (:func:`_engine_response`: a throttle step and an airspeed step with the airframe held) and put in
  as two states, the thrust entering along FGLinearization's throttle column. The sensed U, W are Vt,
  alpha's (U = Vt cos alpha, W = Vt sin alpha), the accelerations C (A x + B u) of those, the thrust the
  engine's.
**Controller** (:func:`controller_gains`): its Jacobian with respect to every sensed signal and to the
reference, by central differences of ``Controller.update`` on deep copies of one frozen copy (no call
changes the controller flown): the bias corrector's learning rates and sigma set to 0 (its weights held,
so the correction is a constant and the measured accelerations drop out), SNAC-NDI's gains held at their
values (its reference model, internal dynamics that only move the gains, then does not act). NDI's exact
inversion (Eq. 22) holds the last elevator command, a one-sample memory: in continuous time it is closed
as u_prev = u (the Jacobian with respect to the held controls solved into the rest). No shipped
controller has other internal dynamics; one with them would need its own states here.

**Sample and hold**: the controller runs every ``dt_s`` and holds its command, about a delay of dt/2;
``hold=True`` (the default) puts a first-order Pade approximant of it at each plant input (0.29 deg of
phase at 1 rad/s for dt 0.01 s).

:func:`linearise_loop` builds the :class:`ClosedLoop`; :meth:`ClosedLoop.loop` breaks it at a plant input
("elevator", "throttle", the other loop closed) or a sensed output ("theta", "U") with the sign that
:func:`harness.analysis.margins.loop_margins` takes (negative feedback, closing as 1 + L).
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import control
import numpy as np

from aircraft_models.actuators import Actuators
from aircraft_models.aircraft import AircraftData, load_aircraft
from aircraft_models.analytic import rhs_kernel
from aircraft_models.longitudinal import LongitudinalDynamics, engine_thrust_kernel
from aircraft_models.states import Controls, LongitudinalState, Observation
from aircraft_models.trim import TrimPoint, trim_level_flight
from controllers.base import Controller, Gains, Reference

__all__ = ["BREAK_POINTS", "ClosedLoop", "ControllerGains", "INPUTS", "LinearPlant", "SENSED", "analytic_plant",
           "controller_gains", "freeze", "jsbsim_plant", "linearise_loop", "operating_point"]

#: the signals a controller senses, in the order of a :class:`LinearPlant`'s outputs and of
#: :attr:`ControllerGains.K`'s columns (units: ft/s, rad/s, rad, ft/s^2, rad/s^2, rad, lbf)
SENSED = ("U", "W", "Q", "theta", "Udot", "Qdot", "elevator", "thrust")
#: the plant's inputs, the controllers' commands: elevator (rad), thrust (lbf)
INPUTS = ("elevator", "thrust")
#: where :meth:`ClosedLoop.loop` may break the loop: plant input index or sensed output index
BREAK_POINTS = {"elevator": ("input", 0), "throttle": ("input", 1), "theta": ("output", 3), "U": ("output", 0)}

#: central-difference steps of the sensed signals (:data:`SENSED`) and of the reference (U, theta)
_STEP_Y = np.array([1e-3, 1e-3, 1e-5, 1e-5, 1e-3, 1e-5, 1e-5, 1e-2])
_STEP_R = np.array([1e-3, 1e-5])
#: central-difference steps of the analytic plant's states and inputs
_STEP_X = np.array([1e-3, 1e-3, 1e-5, 1e-5, 1e-5, 1e-4, 1e-2, 1e-2])
_STEP_U = np.array([1e-5, 1e-2])


@dataclass(frozen=True)
class LinearPlant:
    """x' = A x + B u, y = C x + D u about an operating point: u the commands (:data:`INPUTS`), y the
    sensed signals (:data:`SENSED`), x named by ``state_names`` (deviations from the operating point)."""

    kind: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    #: the sensed signals whose rows are not modelled (zero): a controller reading them is refused
    unmodelled: tuple[str, ...] = ()

    def ss(self) -> control.StateSpace:
        """The plant as a python-control system, signals named."""
        return control.ss(self.A, self.B, self.C, self.D, states=list(self.state_names), inputs=list(INPUTS),
                          outputs=list(SENSED))


def analytic_plant(aircraft: AircraftData, trim: TrimPoint, x: np.ndarray | None = None,
                   command: tuple[float, float] | None = None) -> LinearPlant:
    """The analytic plant linearised (module docstring) at its state ``x`` (default the trim, actuators at
    rest at the trim's controls) and ``command`` (default the trim's controls).

    Parameters
    ----------
    aircraft : the plant's aircraft
    trim : its trim (its altitude and airspeed set the dynamics, as :class:`AnalyticPlant` does)
    x : U, W (ft/s), Q (rad/s), theta (rad), elevator (rad), elevator rate (rad/s), engine and its first
        stage (lbf) (:mod:`aircraft_models.analytic`)
    command : elevator (rad), thrust (lbf) commands

    Returns
    -------
    LinearPlant
    """
    dyn = LongitudinalDynamics(aircraft, trim.altitude_ft, trim.state.U)
    act = Actuators(aircraft.actuators)
    de, T = trim.controls
    x0 = np.array([*map(float, trim.state), de, 0.0, T, T]) if x is None else np.asarray(x, dtype=float)
    p = dyn.p
    u0 = np.array([x0[4], engine_thrust_kernel(p, x0[6], x0[0])] if command is None else command, dtype=float)
    n = len(x0)

    def f(xv: np.ndarray, uv: np.ndarray) -> np.ndarray:
        return np.asarray(rhs_kernel(p, xv, float(uv[0]), float(uv[1]), act.wn2, act.two_zeta_wn, act.inv_tau,
                                     act.two_stage, False, 0.0))

    A = np.empty((n, n))
    for j in range(n):
        h = _STEP_X[j] * max(1.0, abs(x0[j]))
        e = np.zeros(n)
        e[j] = h
        A[:, j] = (f(x0 + e, u0) - f(x0 - e, u0)) / (2 * h)
    B = np.empty((n, 2))
    for j in range(2):
        h = _STEP_U[j] * max(1.0, abs(u0[j]))
        e = np.zeros(2)
        e[j] = h
        B[:, j] = (f(x0, u0 + e) - f(x0, u0 - e)) / (2 * h)
    C = np.zeros((8, n))
    C[:4, :4] = np.eye(4)
    C[4], C[5] = A[0], A[2]  # the sensed accelerations are Eqs. 1-2 at the achieved controls
    C[6, 4] = C[7, 6] = 1.0  # the achieved thrust: the engine state plus the propeller's speed term
    C[7, 0] = dyn.T_U
    D = np.zeros((8, 2))
    D[4], D[5] = B[0], B[2]  # zero: the commands act through the actuators' states
    return LinearPlant("analytic", A, B, C, D, ("U", "W", "Q", "theta", "elevator", "elevator_rate", "thrust",
                                           "engine_stage"))


def _jsbsim_plant(model_aircraft: AircraftData, airspeed_fps: float, altitude_ft: float,
                  state: LongitudinalState | None, controls: Controls | None, altitude: bool = False) -> LinearPlant:
    import jsbsim

    from aircraft_models.jsbsim.plant import JSBSimPlant
    from aircraft_models.jsbsim.properties import PROPERTIES as P

    plant = JSBSimPlant.for_model(model_aircraft)
    try:
        fdm = plant.trimmed_fdm(airspeed_fps, altitude_ft)
        chain, tmap = plant.chain, plant.thrust_map(altitude_ft)
        pitch_trim = fdm[P["pitch_trim"]]
        bias = fdm[P["throttle_cmd"]] - tmap.throttle(fdm[P["thrust"]], fdm[P["U"]])
        if state is not None:  # the run's state, as the plant re-initialises one (JSBSimPlant.reset)
            for key, prop in (("ic_h", "altitude"), ("ic_lat", "lat"), ("ic_lon", "lon"), ("ic_phi", "phi"),
                              ("ic_psi", "psi"), ("ic_v", "V"), ("ic_p", "P"), ("ic_r", "R")):
                fdm[P[key]] = fdm[P[prop]]
            fdm[P["ic_theta"]] = state.theta
            fdm[P["ic_u"]], fdm[P["ic_w"]], fdm[P["ic_q"]] = state.U, state.W, state.Q
            if controls is not None:
                fdm[P["elevator_cmd"]] = chain.norm(controls.elevator) - pitch_trim
                fdm[P["throttle_cmd"]] = min(max(tmap.throttle(controls.thrust, state.U) + bias, 0.0), 1.0)
            fdm.run_ic()
            fdm.get_propulsion().get_steady_state()
            fdm.run_ic()
        de0, U0, T0 = fdm[P["elevator_pos"]], fdm[P["U"]], fdm[P["thrust"]]
        mass, dt_fdm = fdm["inertia/mass-slugs"], fdm.get_delta_t()
        held = {key: fdm[P[prop]] for key, prop in (
            ("ic_h", "altitude"), ("ic_lat", "lat"), ("ic_lon", "lon"), ("ic_phi", "phi"), ("ic_psi", "psi"),
            ("ic_theta", "theta"), ("ic_u", "U"), ("ic_v", "V"), ("ic_w", "W"), ("ic_p", "P"), ("ic_q", "Q"),
            ("ic_r", "R"))}
        lin = jsbsim.FGLinearization(fdm)
        names, unames = tuple(lin.x_names), tuple(lin.u_names)
        A_full = np.asarray(lin.system_matrix, dtype=float)
        B_full = np.asarray(lin.input_matrix, dtype=float)
        x0 = np.asarray(lin.x0, dtype=float)
        fdm.set_dt(dt_fdm)  # FGLinearization leaves the FDM's step at zero
        engine = _engine_response(fdm, held, fdm[P["throttle_cmd"]])
    finally:
        plant.close()
    rigid = ("Vt", "Alpha", "Theta", "Q", "Alt") if altitude else ("Vt", "Alpha", "Theta", "Q")
    keep, r = [names.index(n) for n in rigid], len(rigid)
    z = np.zeros(r - 4)
    A4 = A_full[np.ix_(keep, keep)]
    b_de, b_th = B_full[keep, unames.index("DeCmd")], B_full[keep, unames.index("ThtlCmd")]
    h = 1e-4
    dnorm_dde = (chain.norm(de0 + h) - chain.norm(de0 - h)) / (2 * h)
    dth_dT = (tmap.throttle(T0 + 1.0, U0) - tmap.throttle(T0 - 1.0, U0)) / 2.0
    dth_dU = (tmap.throttle(T0, U0 + 0.5) - tmap.throttle(T0, U0 - 0.5)) / 1.0
    Vt, al = x0[names.index("Vt")], x0[names.index("Alpha")]
    cU4 = np.r_[math.cos(al), -Vt * math.sin(al), 0.0, 0.0, z]
    cW4 = np.r_[math.sin(al), Vt * math.cos(al), 0.0, 0.0, z]
    # FGLinearization puts the engine in its steady state at every perturbation (its throttle column and
    # its U slope are the steady thrust's; its Rpm0 state is left unconnected): its thrust follows throttle
    # and airspeed at once. Its throttle column's direction is the thrust's (along the body x axis);
    # scaled to 1 lbf it is b_T. The steady U slope is taken out of A and the measured engine put back
    # (_engine_response): thrust = t_U dU + x1, x1' = -a1 x1 + x2 + c (k_U - t_U) a0 dU,
    # x2' = -a0 x1 + a0 (k_th dth + (k_U - t_U) dU), dth the adapter's throttle.
    (a0, a1, c), k_th, k_U, t_U = engine
    b_T = b_th * (math.cos(al) / mass) / b_th[0]
    n = r + 2
    A = np.zeros((n, n))
    A[:r, :r] = A4 + np.outer(b_T, (t_U - k_U) * cU4)
    A[:r, r] = b_T
    A[r, r], A[r, r + 1], A[r + 1, r] = -a1, 1.0, -a0
    # dth = dth_dT dT_cmd + dth_dU dU: the adapter inverts the thrust map at the current U
    A[r, :r] = c * (k_U - t_U) * a0 * cU4
    A[r + 1, :r] = a0 * (k_th * dth_dU + k_U - t_U) * cU4
    B = np.zeros((n, 2))
    B[:r, 0] = b_de * dnorm_dde
    B[r + 1, 1] = a0 * k_th * dth_dT
    cU, cW = np.r_[cU4, 0.0, 0.0], np.r_[cW4, 0.0, 0.0]
    cQ, cth = np.eye(n)[3], np.eye(n)[2]
    cT = t_U * cU + np.eye(n)[r]
    C = np.vstack([cU, cW, cQ, cth, cU @ A, cQ @ A, np.zeros(n), cT])
    D = np.zeros((8, 2))
    D[4], D[5] = cU @ B, cQ @ B
    D[6, 0] = 1.0  # the c172p's pitch chain is static: the surface is where the command puts it
    states = ("Vt", "alpha", "theta", "q", *(("h",) if altitude else ()), "thrust_lag", "engine")
    return LinearPlant("jsbsim", A, B, C, D, states)


#: the engine measurement: throttle step (of the throttle), its length and the airspeed step, ft/s
_ENGINE_STEP_THROTTLE, _ENGINE_STEP_S, _ENGINE_STEP_U = 0.01, 8.0, 1.0


def _engine_response(fdm, held: dict[str, float], throttle: float
                     ) -> tuple[tuple[float, float, float], float, float, float]:
    """The FDM's engine and propeller about the held state (the airframe re-initialised every FDM step,
    the engine running on), as a second-order system: ((a0, a1, c), k_th, k_U, t_U). k_th (lbf per unit
    throttle) and k_U (lbf per ft/s) are the steady slopes, t_U the thrust's slope at a held engine (rpm,
    manifold pressure); the thrust's response to throttle is k_th a0 / (s^2 + a1 s + a0) (manifold
    pressure and rpm), the rest of its response to U (k_U - t_U) a0 (c s + 1) / (s^2 + a1 s + a0).
    a0, a1 are fitted to a throttle step, c to an airspeed step."""
    from scipy.optimize import least_squares
    from scipy.signal import lsim

    from aircraft_models.jsbsim.properties import PROPERTIES as P

    def init(du: float = 0.0, th: float = throttle, steady: bool = True) -> float:
        for key, value in held.items():
            fdm[P[key]] = value + (du if key == "ic_u" else 0.0)
        fdm[P["throttle_cmd"]] = th
        fdm.run_ic()
        if steady:
            fdm.get_propulsion().get_steady_state()
            fdm.run_ic()
        return fdm[P["thrust"]]

    def march(n: int) -> np.ndarray:
        out = np.empty(n)
        for k in range(n):
            fdm.run()
            fdm.run_ic()  # back to the held airframe state; the engine keeps its own
            out[k] = fdm[P["thrust"]]
        return out

    dth, dU, dt = _ENGINE_STEP_THROTTLE, _ENGINE_STEP_U, fdm.get_delta_t()
    n = int(round(_ENGINE_STEP_S / dt))
    t = dt * np.arange(0, n + 1)
    k_th = (init(th=throttle + dth) - init(th=throttle - dth)) / (2 * dth)
    k_U = (init(dU) - init(-dU)) / (2 * dU)
    T0 = init()
    t_U = (init(dU, steady=False) - init(-dU, steady=False)) / (2 * dU)
    T0 = init()
    fdm[P["throttle_cmd"]] = throttle + dth
    step = np.r_[0.0, march(n) - T0] / dth  # lbf per unit throttle; a one-sided step: its own gain
    init()
    init(dU, steady=False)
    rest = np.r_[0.0, (march(n) - T0) / dU - t_U]  # -> k_U - t_U
    init()

    def response(b1, b0, a0, a1):  # the step response of (b1 s + b0) / (s^2 + a1 s + a0)
        return lsim(([[-a1, 1.0], [-a0, 0.0]], [[b1], [b0]], [[1.0, 0.0]], [[0.0]]), np.ones_like(t), t)[1]

    fit = least_squares(lambda p: response(0.0, p[2] * p[0], p[0], p[1]) - step, [2.0, 2.5, step[-1]],
                        bounds=([1e-3, 1e-3, 0.0], [1e3, 1e3, np.inf]))
    a0, a1 = fit.x[:2]
    c = least_squares(lambda p: response((k_U - t_U) * a0 * p[0], (k_U - t_U) * a0, a0, a1) - rest,
                      [0.5]).x[0]
    return (float(a0), float(a1), float(c)), float(k_th), float(k_U), float(t_U)


#: JSBSim's trim and its linearisation per (aircraft data, airspeed, altitude), kept per process
_JSBSIM_TRIMS: dict[tuple, TrimPoint] = {}
_JSBSIM_PLANTS: dict[tuple, LinearPlant] = {}


def _key(aircraft: AircraftData, V: float, h: float) -> tuple:
    return (aircraft.name, getattr(aircraft, "jsbsim_model", None), float(V), float(h))


def jsbsim_plant(model_aircraft: AircraftData, airspeed_fps: float, altitude_ft: float,
                 state: LongitudinalState | None = None, controls: Controls | None = None,
                 altitude: bool = False) -> LinearPlant:
    """JSBSim linearised (module docstring) by its FGLinearization about its trim at the condition, or, given
    ``state`` (and the ``controls`` commanded there), about that state. The FDM is the one the controllers'
    model ``model_aircraft`` names (``jsbsim_model``, else c172p). ``altitude``: keep the altitude state
    (default held; module docstring). The trim's linearisation is kept per process (a JSBSim trim,
    linearisation and engine measurement take about 3 s)."""
    if state is not None:
        return _jsbsim_plant(model_aircraft, airspeed_fps, altitude_ft, state, controls, altitude)
    key = (*_key(model_aircraft, airspeed_fps, altitude_ft), bool(altitude))
    if key not in _JSBSIM_PLANTS:
        _JSBSIM_PLANTS[key] = _cached_jsbsim_plant(model_aircraft, airspeed_fps, altitude_ft, altitude)
    return _JSBSIM_PLANTS[key]


def _cached_jsbsim_plant(model_aircraft: AircraftData, airspeed_fps: float, altitude_ft: float,
                         altitude: bool) -> LinearPlant:
    """The trim's linearisation from the user cache (:mod:`aircraft_models.cache`), keyed by the plant's
    :meth:`~aircraft_models.jsbsim.plant.JSBSimPlant.disk_key`, the condition and this module's source."""
    import scipy

    from aircraft_models.cache import cached_json, source_hash
    from aircraft_models.jsbsim.plant import JSBSimPlant

    key = JSBSimPlant.model_disk_key(model_aircraft, airspeed_fps=float(airspeed_fps), altitude_ft=float(altitude_ft),
                                     altitude=bool(altitude), numpy=np.__version__, scipy=scipy.__version__,
                                     linear=source_hash("harness/analysis/linear.py"))

    def compute() -> dict:
        lp = _jsbsim_plant(model_aircraft, airspeed_fps, altitude_ft, None, None, altitude)
        return {"kind": lp.kind, "A": lp.A.tolist(), "B": lp.B.tolist(), "C": lp.C.tolist(), "D": lp.D.tolist(),
                "state_names": list(lp.state_names), "unmodelled": list(lp.unmodelled)}

    v = cached_json("jsbsim-linear", key, compute)
    A, B, C, D = (np.array(v[m], dtype=float) for m in "ABCD")
    return LinearPlant(v["kind"], A, B, C, D, tuple(v["state_names"]), tuple(v["unmodelled"]))


# -- the controller -----------------------------------------------------------------------------------
def freeze(controller: Controller) -> Controller:
    """A deep copy of ``controller`` whose adaptation does not act (module docstring): the bias corrector's
    learning rates and sigma 0, SNAC-NDI's gains held at their current values. The original is untouched."""
    from controllers.ndi import NDIController

    c = copy.deepcopy(controller)
    adaptation = getattr(c, "adaptation", None)
    if adaptation is not None:
        adaptation.eta_u = adaptation.eta_q = adaptation.sigma = 0.0
    if isinstance(c, NDIController):
        held = Gains(*map(float, c.gains))
        c.current_gains = lambda *args, **kwargs: held  # type: ignore[method-assign]
    return c


@dataclass(frozen=True)
class ControllerGains:
    """The frozen controller's linearisation: du = K dy + Kr dr (du: :data:`INPUTS`, dy: :data:`SENSED`,
    dr: the reference U ft/s, theta rad), and the command at the operating point."""

    K: np.ndarray
    Kr: np.ndarray
    command: tuple[float, float]
    #: the normalised controls NDI holds (u_prev of Eq. 22) at the operating point, or None
    held: tuple[float, float] | None = None


def _observation(y: np.ndarray) -> Observation:
    return Observation(LongitudinalState(*map(float, y[:4])), float(y[4]), float(y[5]),
                       Controls(float(y[6]), float(y[7])))


def controller_gains(controller: Controller, t: float, y0: np.ndarray, ref: Reference, dt: float) -> ControllerGains:
    """The Jacobians of a reset controller's command at sensed signals ``y0`` (:data:`SENSED`) and reference
    ``ref`` (module docstring), adaptation frozen; ``controller`` itself is not changed.

    Parameters
    ----------
    controller : reset (and, for a time of a run, holding that time's gains and weights)
    t : the time, s
    y0 : the sensed signals at the operating point
    ref : the reference in force
    dt : the control step, s

    Returns
    -------
    ControllerGains
    """
    from controllers.ndi import NDIController

    frozen = freeze(controller)
    ndi = frozen if isinstance(frozen, NDIController) else None

    def command(y: np.ndarray, r: Reference, held: tuple[float, float] | None) -> np.ndarray:
        c = copy.deepcopy(frozen)
        if held is not None and isinstance(c, NDIController):
            c.held_controls = held
        cmd = c.update(t, _observation(y), r, dt)
        return np.array([cmd.elevator, cmd.thrust], dtype=float)

    held: tuple[float, float] | None = None
    if ndi is not None:  # the fixed point of the held controls at the operating point (u_prev = u)
        inv = ndi.inversion
        held = ndi.held_controls
        for _ in range(50):
            u = command(y0, ref, held)
            n1, n2 = inv.normalised_controls(Controls(float(u[0]), float(u[1])))
            new = (float(n1), float(n2))
            if max(abs(a - b) for a, b in zip(new, held)) < 1e-13:
                held = new
                break
            held = new
    u0 = command(y0, ref, held)
    K = np.empty((2, len(SENSED)))
    for j, h in enumerate(_STEP_Y):
        e = np.zeros(len(SENSED))
        e[j] = h
        K[:, j] = (command(y0 + e, ref, held) - command(y0 - e, ref, held)) / (2 * h)
    Kr = np.empty((2, 2))
    for j, h in enumerate(_STEP_R):
        rp, rm = list(ref), list(ref)
        rp[j] += h
        rm[j] -= h
        Kr[:, j] = (command(y0, Reference(*rp), held) - command(y0, Reference(*rm), held)) / (2 * h)
    if ndi is not None and held is not None:  # close u_prev = u: du = P dy + Jp du  ->  du = (I - Jp)^-1 P dy
        us = np.array(ndi.inversion.us, dtype=float)
        Jp = np.empty((2, 2))
        for j in range(2):
            hp, hm = list(held), list(held)
            hp[j] += 1e-6
            hm[j] -= 1e-6
            Jp[:, j] = (command(y0, ref, (hp[0], hp[1])) - command(y0, ref, (hm[0], hm[1]))) / 2e-6 / us[j]
        M = np.linalg.inv(np.eye(2) - Jp)
        K, Kr = M @ K, M @ Kr
    return ControllerGains(K, Kr, (float(u0[0]), float(u0[1])), held)


# -- the closed loop ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClosedLoop:
    """A linear plant and a frozen controller's gains, the loop closed: du = K dy + Kr dr.

    ``hold_delay_s`` is the sample-and-hold delay (dt/2) put at each plant input as a first-order Pade
    approximant (0: none).
    """

    controller: str
    plant: LinearPlant
    gains: ControllerGains
    hold_delay_s: float = 0.0
    at_s: float | None = None
    #: what the linearisation was about: the state, commands, reference, gains (for reports)
    point: dict = field(default_factory=dict)

    def _plant(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        p = self.plant
        if self.hold_delay_s <= 0.0:
            return p.A, p.B, p.C, p.D
        num, den = control.pade(self.hold_delay_s, 1)
        h = control.ss(control.tf(num, den))
        H = control.append(h, h)
        s = control.ss(p.A, p.B, p.C, p.D) * H
        return s.A, s.B, s.C, s.D

    def _check(self) -> None:
        for name in self.plant.unmodelled:
            j = SENSED.index(name)
            if np.any(np.abs(self.gains.K[:, j]) > 1e-9):
                raise ValueError(f"{self.controller} reads the sensed {name}, which the {self.plant.kind} "
                                 "linearisation does not model")

    @property
    def A(self) -> np.ndarray:
        """The closed loop's state matrix (the plant's states, then the hold's)."""
        self._check()
        A, B, C, D = self._plant()
        K = self.gains.K
        M = np.linalg.inv(np.eye(2) - K @ D)
        return A + B @ M @ K @ C

    def eigenvalues(self) -> np.ndarray:
        """The closed loop's poles, 1/s."""
        return np.linalg.eigvals(self.A)

    def loop(self, break_point: str) -> control.StateSpace:
        """The loop broken at ``break_point`` (:data:`BREAK_POINTS`), the others closed, as L of a
        negative-feedback loop (``loop_margins`` applies): at a plant input, from the signal injected into the
        plant to the controller's command there, negated; at a sensed output, from the value the
        controller is given to the plant's, negated."""
        if break_point not in BREAK_POINTS:
            raise ValueError(f"unknown break point {break_point!r}; one of {', '.join(BREAK_POINTS)}")
        self._check()
        A, B, C, D = self._plant()
        K = self.gains.K
        kind, i = BREAK_POINTS[break_point]
        if kind == "input":
            E = np.eye(2)
            E[i, i] = 0.0  # the broken input is driven from outside
            ei = np.eye(2)[:, [i]]
            N = np.linalg.inv(np.eye(2) - K @ D @ E)  # u_c = K (C x + D (E u_c + e_i r))
            Ac = A + B @ E @ N @ K @ C
            Bc = B @ E @ N @ K @ D @ ei + B @ ei
            Cc = (N @ K @ C)[[i]]
            Dc = (N @ K @ D @ ei)[[i]]
        else:
            S = np.eye(len(SENSED))
            S[i, i] = 0.0  # the controller is given r for the broken output
            ei = np.eye(len(SENSED))[:, [i]]
            M = np.linalg.inv(np.eye(2) - K @ S @ D)  # u = K (S (C x + D u) + e_i r)
            Ac = A + B @ M @ K @ S @ C
            Bc = B @ M @ K @ ei
            Cc = C[[i]] + D[[i]] @ M @ K @ S @ C
            Dc = D[[i]] @ M @ K @ ei
        return control.ss(Ac, -Bc, Cc, -Dc, inputs=[f"{break_point}_in"], outputs=[f"{break_point}_out"],
                          name=f"L_{break_point}")

    def pitch_response(self) -> control.StateSpace:
        """The closed loop's pitch attitude over its pitch-attitude command, theta/theta_cmd (rad/rad)."""
        return self._from_pitch_command(["theta"])

    def flight_path_response(self) -> control.StateSpace:
        """The closed loop's flight-path angle over its pitch-attitude command, gamma/theta_cmd (rad/rad):
        gamma = theta - alpha, alpha = W / U at the operating point (small perturbations)."""
        return self._from_pitch_command(["gamma"])

    def _from_pitch_command(self, outputs: list[str]) -> control.StateSpace:
        self._check()
        A, B, C, D = self._plant()
        K, Kr = self.gains.K, self.gains.Kr[:, [1]]
        M = np.linalg.inv(np.eye(2) - K @ D)
        th, w = SENSED.index("theta"), SENSED.index("W")
        if outputs == ["theta"]:
            Cy, Dy = C[[th]], D[[th]]
        else:
            U0 = float(self.point["state"][0])  # (U, W, Q, theta) of the operating point
            Cy, Dy = C[[th]] - C[[w]] / U0, D[[th]] - D[[w]] / U0
        return control.ss(A + B @ M @ K @ C, B @ M @ Kr, Cy + Dy @ M @ K @ C, Dy @ M @ Kr,
                          inputs=["theta_cmd"], outputs=outputs, name=f"{outputs[0]}/theta_cmd")


def operating_point(result, at_s: float) -> dict:
    """The state, achieved and commanded controls, reference, gains and bias weights of a flown run at
    ``at_s`` (the logged step nearest it), physical units (rad, rad/s)."""
    t = np.asarray(result.t)
    if len(t) == 0:
        raise ValueError(f"{result.controller}: the run logged nothing")
    k = int(np.clip(np.searchsorted(t, at_s - 1e-9), 0, len(t) - 1))
    c, tel = result.channels, result.telemetry
    r = math.radians
    out = {"t_s": float(t[k]), "state": LongitudinalState(float(c["U_fps"][k]), float(c["W_fps"][k]),
                                                            r(float(c["Q_dps"][k])), r(float(c["theta_deg"][k]))),
           "controls": Controls(r(float(c["elevator_deg"][k])), float(c["thrust_lbf"][k])),
           "command": Controls(r(float(c["elevator_cmd_deg"][k])), float(c["thrust_cmd_lbf"][k])),
           "reference": Reference(float(c["U_ref_fps"][k]), r(float(c["theta_ref_deg"][k])))}
    if all(g in tel for g in ("ku", "kq", "ktheta")):
        out["gains"] = Gains(*(float(tel[g][k]) for g in ("ku", "kq", "ktheta")))
    if "abc_w_velocity" in tel:
        out["weights"] = (float(tel["abc_w_velocity"][k]), float(tel["abc_w_pitch"][k]))
    return out


def linearise_loop(sc, controller_entry: str, plant_kind: str = "analytic", at_s: float | None = None,
                   result=None, hold: bool = True, trim: TrimPoint | None = None,
                   altitude: bool = False) -> ClosedLoop:
    """The closed loop of ``controller_entry`` in scenario ``sc`` on ``plant_kind``, linearised about the
    plant's trim (``at_s`` None: the controller reset there, its gains the scenario's, its weights zero, the
    reference the trim) or about the state of a flown run at ``at_s`` (its gains, weights, reference and
    commands then; ``result`` the flown run, required with ``at_s``).

    The plant is healthy: a failure acting at ``at_s`` is not in the linearisation (its state is).

    Parameters
    ----------
    sc : the scenario (:class:`harness.scenario.Scenario`)
    controller_entry : a controller of the registry (``ndi``, ``snac_ndi+abc``...)
    plant_kind : ``"analytic"`` or ``"jsbsim"``
    at_s : a time of the run, s, or None for the trim
    result : the flown run (:class:`~harness.loop.simulate.RunResult`), required when ``at_s`` is given
    hold : put the sample-and-hold's dt/2 delay at the plant inputs (module docstring)
    trim : the plant's trim at the scenario's condition, if known (default: trimmed here)
    altitude : JSBSim only: keep the altitude state (default held; module docstring)

    Returns
    -------
    ClosedLoop
    """
    from controllers import registry
    from controllers.ndi import NDIController
    from harness.assembly import controller_model, controller_settings
    from harness.plants import model_aircraft

    aircraft = load_aircraft(model_aircraft(sc, plant_kind))
    V, h = sc.trim.airspeed_fps, sc.trim.altitude_ft
    model = controller_model(aircraft, V, h)
    controller = registry.build(controller_entry, controller_settings(sc, aircraft))
    if plant_kind not in ("analytic", "jsbsim"):
        raise ValueError(f"no linearisation of plant {plant_kind!r}")
    if trim is None:
        trim = trim_level_flight(aircraft, V, h) if plant_kind == "analytic" else _jsbsim_trim(aircraft, V, h)
    point: dict = {}
    if at_s is None:
        state, controls, ref, t = trim.state, trim.controls, Reference(trim.state.U, trim.state.theta), 0.0
    else:
        if result is None:
            raise ValueError(f"{controller_entry}: linearising at {at_s:g} s needs the flown run (result)")
        point = operating_point(result, at_s)
        state, controls, ref, t = point["state"], point["controls"], point["reference"], point["t_s"]
    if plant_kind == "analytic":
        dyn = LongitudinalDynamics(aircraft, trim.altitude_ft, trim.state.U)
        engine = controls.thrust - (engine_thrust_kernel(dyn.p, 0.0, float(state.U)))  # its state, at rest
        x = np.array([*map(float, state), controls.elevator, 0.0, engine, engine])
        plant = analytic_plant(aircraft, trim, x, tuple(point["command"]) if point else None)
        Udot, _, Qdot, _ = dyn.derivatives(float(state.U), float(state.W), float(state.Q), float(state.theta),
                                           controls.elevator, controls.thrust)
    else:
        plant = jsbsim_plant(aircraft, V, h, state if point else None, point.get("command") if point else None,
                             altitude)
        Udot = Qdot = 0.0  # at the trim; a frozen controller does not read them
    y0 = np.array([*map(float, state), Udot, Qdot, controls.elevator, controls.thrust])
    obs = _observation(y0)
    controller.reset(model, obs)
    if point.get("gains") is not None and hasattr(controller, "gains"):
        controller.gains = point["gains"]
    adaptation = getattr(controller, "adaptation", None)
    if point.get("weights") is not None and adaptation is not None:
        adaptation.w_u, adaptation.w_q = point["weights"]
    if point and isinstance(controller, NDIController):
        n1, n2 = controller.inversion.normalised_controls(point["command"])
        controller.held_controls = (float(n1), float(n2))
    gains = controller_gains(controller, t, y0, ref, sc.dt_s)
    info = {"t_s": t, "state": tuple(map(float, state)), "reference": tuple(map(float, ref)),
            "command": gains.command, "gains": tuple(map(float, getattr(controller, "gains", ()) or ()))}
    return ClosedLoop(controller_entry, plant, gains, sc.dt_s / 2.0 if hold else 0.0, at_s, info)


def _jsbsim_trim(aircraft: AircraftData, V: float, h: float) -> TrimPoint:
    """JSBSim's trim at the condition, kept per process."""
    from aircraft_models.jsbsim.plant import JSBSimPlant

    key = _key(aircraft, V, h)
    if key not in _JSBSIM_TRIMS:
        plant = JSBSimPlant.for_model(aircraft)
        try:
            _JSBSIM_TRIMS[key] = plant.trim(V, h)
        finally:
            plant.close()
    return _JSBSIM_TRIMS[key]
