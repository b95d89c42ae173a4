"""From a scenario to results: build the plant, trim, the controllers' model and the
controllers; fly each controller in a fresh plant; score each run with Eq. 42, measure it
(harness/judge/metrics.py) and judge it against the scenario's criteria (harness/judge/verdicts.py)."""
from __future__ import annotations

import math
import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aircraft_models.affine import AffineModel, controllers_model
from aircraft_models.aircraft import AircraftData, load_aircraft
from aircraft_models.states import LongitudinalState
from aircraft_models.trim import TrimPoint, nearest_steady_point, steady_point
from controllers import registry
from harness.analysis import analyse_run
from harness.assembly import controller_model, controller_settings, snac_ndi_floor
from harness.judge.cost import cost_integrals_kernel, desired_vector, weights
from harness.judge.metrics import GustIntensity, air_relative, run_metrics
from harness.judge.verdicts import CriteriaSet, judge, scenario_criteria, verdict_reason
from harness.loop.layer import Layer
from harness.loop.records import COST_CHANNELS
from harness.loop.simulate import ReferenceSchedule, RunResult, StepCommand, simulate
from harness.plants import entry as plant_entry
from harness.plants import make_plant, model_aircraft
from harness.scenario import Scenario

__all__ = ["ScenarioOutcome", "ScenarioSetup", "check_critics", "controller_model", "controller_settings",
           "criteria_for", "desired_point", "gust_intensity", "infeasible_commands", "initial_state", "judge_run",
           "make_plant", "measure_run", "prepare_scenario", "reference_schedule", "run_scenario", "scenario_layer",
           "score", "tracking_desired", "trim_plant"]


@dataclass
class ScenarioOutcome:
    """What :func:`run_scenario` produced: the scenario, the plant's trim, the desired point of Eq. 42
    (``desired``: the steady state at the final command, or the scenario's ``cost_reference``) and one
    :class:`~harness.loop.simulate.RunResult` per controller, in the scenario's order.
    """

    scenario: Scenario
    plant_trim: TrimPoint
    desired: TrimPoint
    runs: list[RunResult]


def trim_plant(plant_kind: str, aircraft: AircraftData, sc: Scenario) -> TrimPoint:
    """The trim of a fresh plant of kind ``plant_kind`` at the scenario's condition (the plant closed after).

    Raises
    ------
    TrimError, PlantError
        The plant cannot trim at the scenario's condition (or cannot be built).
    """
    probe = make_plant(plant_kind, aircraft, sc)
    try:
        return probe.trim(sc.trim.airspeed_fps, sc.trim.altitude_ft)
    finally:
        probe.close()


def scenario_layer(sc: Scenario, aircraft: AircraftData, model: AffineModel) -> Layer:
    """The run's failures, sensors and atmosphere (:class:`~harness.loop.layer.Layer`); a model-error failure's
    model keeps the healthy model's normalisation, for other aircraft data."""

    def erroneous_model(believed: AircraftData) -> AffineModel:
        return controllers_model(believed, model.norm)  # the healthy model's normalisation, another aircraft

    return Layer(sc.failures, sc.sensors, sc.atmosphere, sc.seed, aircraft=aircraft, model_for=erroneous_model,
                 airspeed_fps=sc.trim.airspeed_fps, altitude_ft=sc.trim.altitude_ft)


def reference_schedule(sc: Scenario, trim: TrimPoint) -> ReferenceSchedule:
    """The scenario's commands as the reference the controllers track, from ``trim`` (sizes in ft/s and rad)."""
    return ReferenceSchedule(trim, [StepCommand(c.channel, c.time_s, c.size if c.channel == "U" else
                                                math.radians(c.size)) for c in sc.commands])


def criteria_for(sc: Scenario) -> CriteriaSet:
    """The criteria the scenario's runs are judged on: the defaults with its ``criteria:``, those after a
    failure when it has one, and the turbulence criteria in place of the calm-air ones in continuous turbulence."""
    turbulent = sc.atmosphere is not None and sc.atmosphere.turbulence is not None
    return scenario_criteria(sc.criteria, has_failures=bool(sc.failures), continuous_turbulence=turbulent)


def initial_state(trim: TrimPoint, sc: Scenario) -> LongitudinalState:
    """The state a run starts from: the plant's trim plus the scenario's ``initial_offset``.

    Parameters
    ----------
    trim : TrimPoint
        The plant's trim.
    sc : Scenario
        Its ``initial_offset`` is in ft/s and deg, deg/s.

    Returns
    -------
    LongitudinalState
        U, W (ft/s), Q (rad/s), theta (rad).
    """
    o, s = sc.initial_offset, trim.state
    return LongitudinalState(s.U + o.U_fps, s.W + o.W_fps, s.Q + math.radians(o.Q_dps),
                             s.theta + math.radians(o.theta_deg))


def desired_point(aircraft: AircraftData, trim: TrimPoint, ref_U: float, ref_theta: float,
                  sc: Scenario, plant_kind: str) -> TrimPoint:
    """The desired values of Eq. 42: the steady state at the commanded outputs.

    A scenario's ``cost_reference`` holds absolute values for its analytic aircraft (the
    paper's printed desired values); on JSBSim, another aircraft with another trim, it is ignored.
    A command with no steady state (beyond the engine's ceiling there) is scored against the nearest
    that exists (:func:`~aircraft_models.trim.nearest_steady_point`), as SNAC-NDI flies it; the
    verdict's ``commands`` entry says so (:func:`infeasible_commands`).
    """
    cr = sc.cost_reference if plant_entry(plant_kind).paper else type(sc.cost_reference)()
    U = cr.U_fps if cr.U_fps is not None else ref_U
    th = math.radians(cr.theta_deg) if cr.theta_deg is not None else ref_theta
    return nearest_steady_point(aircraft, trim, U, th, trim.altitude_ft)[0]


def tracking_desired(aircraft: AircraftData, trim: TrimPoint, reference: ReferenceSchedule, times: list[float],
                     altitude_ft: float) -> list[tuple[float, TrimPoint]]:
    """(start, desired point) of each stretch between commands: the steady state at the command in
    force (the trim before the first). Jperf against these (``jperf_tracking``) grades tracking of a
    command sequence; Eq. 42 as the paper scores it (every sample against the final command) grades
    a doublet, whose final command is the trim, as if following it were an error."""
    out: list[tuple[float, TrimPoint]] = []
    for t0 in [0.0, *sorted(set(times))]:
        ref = reference(t0)
        out.append((t0, steady_point(aircraft, trim, ref.U, ref.theta, altitude_ft)))
    return out


def check_critics(sc: Scenario, plant_kind: str | None = None) -> None:
    """Read and verify every trained critic the scenario's controllers fly on ``plant_kind``, so that a
    missing, damaged or foreign critic is refused (:class:`~controllers.snac.CriticArtifactError`,
    :class:`~controllers.snac.CriticNotFoundError`) before anything flies, not after the other
    controllers have. The critics stay in the process's cache, so the flight reads them no second time."""
    if not any(registry.uses_critic(entry) for entry in sc.controllers):
        return
    from controllers.snac import cached_critic

    cached_critic(load_aircraft(model_aircraft(sc, plant_kind or sc.plant)))  # the aircraft run_scenario models


def run_scenario(sc: Scenario, plant_kind: str | None = None,
                 progress: Callable[[int], None] | None = None, shared: dict | None = None) -> ScenarioOutcome:
    """Fly every controller of ``sc``, each in a fresh plant from the same trim, then score (Eqs. 42, 13),
    measure and judge each run.

    Parameters
    ----------
    sc : Scenario
        The scenario (:func:`harness.scenario.load_scenario`).
    plant_kind : str, optional
        ``"analytic"`` or ``"jsbsim"``; default the scenario's ``plant``.
    progress : callable, optional
        Called with the number of steps flown since its last call.
    shared : dict, optional
        What scenarios flown one after another share, kept by the caller (:func:`prepare_scenario`).

    Returns
    -------
    ScenarioOutcome
        The trim, the desired point and one judged RunResult per controller, in the scenario's order.
        A controller that cannot be built or raises while flying gives a run of status ``failed`` with
        the reason; the others still fly.

    Raises
    ------
    TrimError, PlantError
        The plant cannot trim at the scenario's condition (or cannot be built).
    """
    shared = {} if shared is None else shared  # the controllers share the reference's arrays at least
    setup = prepare_scenario(sc, plant_kind, shared)
    runs = []
    for entry in sc.controllers:
        plant = make_plant(setup.plant_kind, setup.aircraft, sc)
        try:
            controller = _controller(shared, entry, setup.settings)
            result = simulate(plant, controller, setup.model, setup.plant_trim, setup.initial, setup.reference,
                              sc.duration_s, sc.dt_s, setup.layer, progress, shared)
        except Exception as exc:  # one broken controller must not take the others down
            last = traceback.extract_tb(exc.__traceback__)[-1]
            result = RunResult(entry, setup.plant_kind, np.zeros(0), {}, {}, "failed",
                               f"{type(exc).__name__}: {exc} ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})")
        finally:
            plant.close()
        setup.judge(result)
        runs.append(result)
    return ScenarioOutcome(sc, setup.plant_trim, setup.desired, runs)


@dataclass
class ScenarioSetup:
    """What every run of a scenario on one plant shares (:func:`prepare_scenario`): the controllers' aircraft
    data and model, the plant's trim, the reference, the desired point of Eq. 42 and the tracking
    segments (:func:`tracking_desired`), the controllers' settings, the layer (failures, sensors,
    atmosphere), the initial state, the criteria and the verdict's notices."""

    scenario: Scenario
    plant_kind: str
    aircraft: AircraftData
    plant_trim: TrimPoint
    model: AffineModel
    reference: ReferenceSchedule
    desired: TrimPoint
    segments: list[tuple[float, TrimPoint]]
    settings: registry.ControllerSettings
    layer: Layer
    initial: LongitudinalState
    criteria: CriteriaSet
    notices: list[str]

    def judge(self, result: RunResult) -> None:
        """Score, measure and judge a flown run of this scenario, as :func:`run_scenario` does each of its runs."""
        score(result, self.desired, self.model, self.segments)
        judge_run(result, self.scenario, self.criteria, self.aircraft, self.plant_trim, self.notices)


def prepare_scenario(sc: Scenario, plant_kind: str | None = None, shared: dict | None = None) -> ScenarioSetup:
    """Everything :func:`run_scenario` builds once for all the controllers of ``sc`` on ``plant_kind``
    (default the scenario's ``plant``); the :class:`ScenarioSetup`.

    ``shared``: a memo the caller keeps over scenarios that share much (a batch of a campaign's samples): the
    aircraft data, the plant's trim, the controllers' model and what the commands give (the reference, the
    desired points of Eq. 42, the verdict's notices) are made once for each of what defines them, and taken
    from it after (the same objects: the compiled loop's arrays made from them are then shared too).

    Raises
    ------
    TrimError, PlantError
        The plant cannot trim at the scenario's condition (or cannot be built).
    """
    memo: dict = {} if shared is None else shared
    plant_kind = plant_kind or sc.plant
    name = model_aircraft(sc, plant_kind)
    # the same object while its file is unchanged (load_aircraft's cache); looked up once a batch (its path, a stat)
    aircraft = _memo(memo, ("aircraft", name), lambda: load_aircraft(name))
    # the plant's trim: its aircraft, its condition and how it steps (make_plant reads dt_s and jsbsim)
    condition = (plant_kind, name, sc.trim, sc.dt_s, sc.jsbsim)
    plant_trim = _memo(memo, ("trim", condition), lambda: trim_plant(plant_kind, aircraft, sc))
    model = _memo(memo, ("model", name, sc.trim),
                  lambda: controller_model(aircraft, sc.trim.airspeed_fps, sc.trim.altitude_ft))
    reference, desired, segments, notices = _memo(
        memo, ("commands", condition, tuple(sc.commands), sc.cost_reference),
        lambda: _commanded(sc, plant_kind, aircraft, plant_trim, model))
    return ScenarioSetup(sc, plant_kind, aircraft, plant_trim, model, reference, desired, segments,
                         controller_settings(sc, aircraft), scenario_layer(sc, aircraft, model),
                         initial_state(plant_trim, sc), criteria_for(sc), notices)


#: entries a :func:`prepare_scenario` memo holds at most (a batch's samples share a few)
_MEMO_ENTRIES = 256


def _memo(memo: dict, key: tuple, make: Callable):
    """``memo[key]``, made by ``make()`` the first time (the memo emptied when full; what raises is not kept)."""
    if key not in memo:
        if len(memo) >= _MEMO_ENTRIES:
            memo.clear()
        memo[key] = make()
    return memo[key]


def _controller(memo: dict, entry: str, settings: registry.ControllerSettings):
    """The controller ``entry`` names with ``settings``: the one this thread built for them before, from
    ``memo`` (every run resets its controller, which clears every adaptive state: Controller.reset), else
    built (:func:`controllers.registry.build`). Per thread: threads flying a batch together each fly their own."""
    return _memo(memo, ("controller", threading.get_ident(), entry, settings), lambda: registry.build(entry, settings))


def _commanded(sc: Scenario, plant_kind: str, aircraft: AircraftData, plant_trim: TrimPoint, model: AffineModel
               ) -> tuple[ReferenceSchedule, TrimPoint, list[tuple[float, TrimPoint]], list[str]]:
    """What the scenario's commands give from the plant's trim: the reference, the desired point of Eq. 42,
    the tracking segments and the verdict's notices (:func:`prepare_scenario`)."""
    reference = reference_schedule(sc, plant_trim)
    final = reference.final()
    desired = desired_point(aircraft, plant_trim, final.U, final.theta, sc, plant_kind)
    times = [c.time_s for c in sc.commands]
    try:
        segments = tracking_desired(aircraft, plant_trim, reference, times, sc.trim.altitude_ft)
    except (ValueError, ArithmeticError):  # TrimError: a commanded point without a steady state, so no
        # tracking cost; the paper's Jperf stands
        segments = []
    return reference, desired, segments, infeasible_commands(model, reference, times)


def score(result: RunResult, desired: TrimPoint, model: AffineModel,
          segments: list[tuple[float, TrimPoint]] | None = None) -> None:
    """Jperf (Eq. 42), the normalised cost SNAC minimises (Eq. 13), final tracking errors, and Eq. 42
    against the command in force (``jperf_tracking``, :func:`tracking_desired`).

    The integrals are one pass of :func:`~harness.judge.cost.cost_integrals_kernel` over the logged channels (a
    channel a row, as the compiled loops log them): the sums of :func:`~harness.judge.cost.jperf` and
    :func:`~harness.judge.cost.normalised_cost` over the cost signals, without their copies."""
    if len(result.t) < 2:
        result.info.update(jperf=math.nan, j_normalised=math.nan)
        return
    c = result.channels
    t = np.ascontiguousarray(result.t, dtype=float)
    sig = np.array([c[name] for name in COST_CHANNELS], dtype=float)  # (6, samples)
    n, d = len(t), desired_vector(desired)
    # the integrals of one pass: Eq. 42 and Eq. 13 over the run, then Eq. 42 over each stretch between commands
    bounds, points, scales = [(0, n), (0, n)], [d, d], [_UNSCALED, 1.0 / model.norm.cost_scale()]
    tracking = bool(segments) and result.status == "ok"
    if tracking:
        ends = [s[0] for s in segments[1:]] + [math.inf]
        for (t0, point), t1 in zip(segments, ends):  # the samples t0 <= t <= t1 (t ascending)
            i0, i1 = int(t.searchsorted(t0 - 1e-9, "left")), int(t.searchsorted(t1 + 1e-9, "right"))
            if i1 - i0 >= 2:
                bounds.append((i0, i1))
                points.append(desired_vector(point))
                scales.append(_UNSCALED)
    J, Jn, *tracked = (float(v) for v in cost_integrals_kernel(t, sig, np.array(bounds, np.int64), np.array(points),
                                                               np.array(scales), _WEIGHTS))
    # a cost over a run that ended early is not comparable: keep it apart
    result.info["jperf"] = J if result.status == "ok" else math.nan
    if tracking:
        result.info["jperf_tracking"] = sum(tracked, 0.0)
    if result.status != "ok":
        result.info["jperf_to_t_end"] = J
    result.info["j_normalised"] = Jn
    # the controllers track airspeed: in wind the error is air-relative; the last sample of what air_relative reads
    # is all the final errors need
    air = air_relative({k: c[k][-1:] for k in _AIR_CHANNELS if k in c})
    result.info["final_U_error_fps"] = float(air["U_fps"][-1] - c["U_ref_fps"][-1])
    result.info["final_theta_error_deg"] = float(c["theta_deg"][-1] - c["theta_ref_deg"][-1])


#: Eq. 42's scale: none (the physical units); and its weights (the kernel only reads them)
_UNSCALED, _WEIGHTS = np.ones(len(COST_CHANNELS)), weights()
#: the channels :func:`~harness.judge.metrics.air_relative` reads
_AIR_CHANNELS = ("U_fps", "W_fps", "wind_u_fps", "wind_w_fps")


def gust_intensity(sc: Scenario, trim: TrimPoint, aircraft: AircraftData) -> GustIntensity | None:
    """The scenario's continuous turbulence as judging needs it (at the trim altitude and airspeed), or None in
    calm air. The speed loop's bandwidth is the slowest a controller may fly: NDI's ku, or SNAC-NDI's floor
    under it (a slower loop leaves more of the gust in the error), the floor the controllers of ``aircraft``
    fly with (:func:`harness.assembly.snac_ndi_floor`)."""
    turb = sc.atmosphere.turbulence if sc.atmosphere is not None else None
    if turb is None:
        return None
    sigma_u, sigma_w, L_u, _ = turb.parameters(sc.trim.altitude_ft)
    return GustIntensity(float(sigma_u), float(sigma_w), float(L_u), float(trim.airspeed_fps),
                         float(min(sc.gains.ku, snac_ndi_floor(sc, aircraft).ku)))


def infeasible_commands(model: AffineModel, reference: ReferenceSchedule, times: list[float]) -> list[str]:
    """One phrase per commanded point the controllers' model has no steady state at (the actuators cannot hold
    it), with how far towards it the nearest one lies (:func:`aircraft_models.trim.nearest_steady_point`, what
    SNAC-NDI's reference model flies instead)."""
    trim = model.norm.trim
    out = []
    for t0 in sorted(set(times)):
        ref = reference(t0)
        _, fraction = nearest_steady_point(model.aircraft, trim, ref.U, ref.theta, trim.altitude_ft)
        if fraction < 1.0:
            out.append(f"the command in force from {t0:g} s (U {ref.U:.1f} ft/s, theta {math.degrees(ref.theta):.2f} "
                       f"deg) has no steady state within the actuators' limits; the nearest is {fraction:.2f} of "
                       "the way to it")
    return out


def measure_run(result: RunResult, sc: Scenario, aircraft: AircraftData, trim: TrimPoint) -> dict:
    """The run's time-domain metrics (:func:`harness.judge.metrics.run_metrics`) with what the scenario, the
    controllers' aircraft and the plant's trim give them; the margins are :func:`judge_run`'s."""
    return run_metrics(result, commands=sc.commands, failures=sc.failures, initial_offset=sc.initial_offset,
                       actuators=aircraft.actuators, trim=trim, g_fps2=aircraft.mass.g_fps2,
                       gusts=sc.atmosphere.gusts if sc.atmosphere else (),
                       weight_limits=(sc.adaptation.max_weight_velocity, sc.adaptation.max_weight_pitch),
                       turbulence=gust_intensity(sc, trim, aircraft))


def judge_run(result: RunResult, sc: Scenario, criteria: CriteriaSet, aircraft: AircraftData,
              trim: TrimPoint, notices: list[str] | None = None) -> None:
    """Fill the run's metrics (harness/judge/metrics.py; with the stability margins of harness.analysis when the
    scenario's ``analysis.margins`` is on), its analysis, evaluated criteria and verdict (harness/judge/verdicts.py).
    ``notices``: what the verdict reports without judging (:func:`infeasible_commands`)."""
    result.metrics = measure_run(result, sc, aircraft, trim)
    analysis = analyse_run(sc, result, result.plant, trim)  # {} unless the scenario's analysis asks
    result.metrics.update(analysis.pop("metrics", {}))
    result.analysis.update(analysis)
    result.criteria, result.verdict = judge(result.status, result.metrics, criteria, notices)
    result.verdict_reason = verdict_reason(result.criteria)
