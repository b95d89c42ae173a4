"""A Gymnasium environment over any scenario, on either plant, judged as ``harness run`` judges (docs/gym.md).

:class:`HarnessEnv` flies one policy per episode through the scenario as :func:`harness.run.run_scenario`
flies each of its controllers: the same setup (:func:`harness.run.prepare_scenario`: trim, reference,
controllers' model, failures, sensors, atmosphere), the same start (:func:`harness.loop.simulate.start`) and
the same loop, the Python one (:class:`harness.loop.pyloop.Flight`, one :meth:`~harness.loop.pyloop.Flight.
advance` a step), with the policy in the controller's place. At the episode's end the run is scored,
measured and judged by :meth:`harness.run.ScenarioSetup.judge`, and ``info`` carries its metrics and verdict.

Observations (:data:`OBSERVATION_NAMES`) are what a controller sees: the sensed state and accelerations (air
data in wind, then the scenario's sensor errors), the achieved controls, the reference in force, the
tracking errors and the time. Actions are two numbers in [-1, 1] (:data:`ACTION_NAMES`): with
``action="direct"`` the elevator and thrust commands mapped linearly onto the actuators' travel; with
``action="residual"`` a residual added to a shipped controller's command, ``residual_scale`` of each
actuator's half-travel at +-1 (zero: the controller alone, the episode ``harness run`` flies).

Needs the ``[gym]`` extra (``pip install 'snac-ndi-harness[gym]'``); ``import harness`` never imports it.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # one line naming the extra, not gymnasium's traceback
    raise ImportError("harness.gym needs gymnasium: pip install 'snac-ndi-harness[gym]'") from None
import numpy as np

from aircraft_models.affine import AffineModel
from aircraft_models.plant import Plant
from aircraft_models.states import Controls, Observation
from aircraft_models.trim import TrimPoint
from controllers import registry
from controllers.base import Controller, Reference
from harness.api import scenario_with
from harness.judge.cost import jperf
from harness.loop.pyloop import Flight, channel_row
from harness.loop.records import CHANNELS, COST_CHANNELS, RunResult
from harness.loop.simulate import start
from harness.plants import entry as plant_entry
from harness.plants import make_plant
from harness.run import ScenarioOutcome, ScenarioSetup, prepare_scenario, scenario_layer
from harness.scenario import Scenario, load_scenario

__all__ = ["ACTION_NAMES", "ACTIONS", "ENV_ID", "OBSERVATION_NAMES", "HarnessEnv", "Transition", "tracking_reward"]

#: the observation's entries, in order: what the controller senses (U, W air-relative in wind, then through
#: the sensors), the achieved controls, the reference in force, reference minus sensed, and the time
OBSERVATION_NAMES = ("U_fps", "W_fps", "Q_dps", "theta_deg", "Udot_fps2", "Qdot_dps2", "elevator_deg",
                     "thrust_lbf", "U_ref_fps", "theta_ref_deg", "U_error_fps", "theta_error_deg", "t_s")
#: the action's entries, in order, each in [-1, 1]
ACTION_NAMES = ("elevator", "thrust")
#: the action modes: the commands themselves, or a residual on a shipped controller's
ACTIONS = ("direct", "residual")


@dataclass(frozen=True)
class Transition:
    """One step as a reward function sees it (:func:`tracking_reward`, or the ``reward`` of :class:`HarnessEnv`).

    ``before`` and ``after`` are the plant's true observations at ``t_s`` and ``t_s + dt_s`` (``after`` is
    ``before`` when no plant step was flown: the command was not finite, or the plant failed), ``seen`` what
    the policy saw at ``t_s``, ``command`` what the plant was commanded (elevator rad, thrust lbf),
    ``desired`` the steady state at the command in force (the desired point of Eq. 42's tracking form,
    ``jperf_tracking``), ``terminated`` whether the run ended early here, ``remaining_s`` the scenario's time
    left after this step.
    """

    t_s: float
    dt_s: float
    before: Observation
    after: Observation
    seen: Observation
    reference: Reference
    command: Controls
    desired: TrimPoint
    terminated: bool
    remaining_s: float

    @property
    def flown(self) -> bool:
        """Whether the plant stepped (``after`` is a new observation)."""
        return self.after is not self.before


def _cost_row(obs: Observation, tr: Transition) -> np.ndarray:
    row = dict(zip(CHANNELS, channel_row(obs, tr.command, tr.reference)))
    return np.array([row[c] for c in COST_CHANNELS])


def tracking_reward(tr: Transition) -> float:
    """The default reward: minus Eq. 42 over the step against the command in force, so that an episode's
    rewards sum to minus the run's ``jperf_tracking``; a step that ends the run early also pays the
    rest of the episode at the cost rate of its last state (the last finite one), so that leaving the
    envelope is never cheaper than flying on.

    Parameters
    ----------
    tr : the step

    Returns
    -------
    the reward (Eq. 42's units: ft^2/s, deg^2 s, lbf^2 s weighted by Qc, Rc)
    """
    before = _cost_row(tr.before, tr)
    cost = 0.0
    last = before
    if tr.flown:
        after = _cost_row(tr.after, tr)
        cost = jperf(np.array([tr.t_s, tr.t_s + tr.dt_s]), np.vstack([before, after]), tr.desired)
        last = after if np.all(np.isfinite(after)) else before
    if tr.terminated and tr.remaining_s > 0:
        t1 = tr.t_s + tr.dt_s if tr.flown else tr.t_s
        cost += jperf(np.array([t1, t1 + tr.remaining_s]), np.vstack([last, last]), tr.desired)
    return -float(cost)


class _Policy:
    """The controller slot of the run in ``direct`` mode: the command the environment sets, and the raw
    action as telemetry."""

    telemetry_names: tuple[str, ...] = ("action_elevator", "action_thrust")

    def __init__(self, name: str, trim: TrimPoint) -> None:
        self.name: str = name
        self.command = Controls(*trim.controls)
        self.action: tuple[float, ...] = (math.nan, math.nan)

    def reset(self, model: AffineModel, observation: Observation) -> None:
        """Nothing to clear: the policy is the caller's."""

    def update(self, t: float, obs: Observation, ref: Reference, dt: float) -> Controls:
        """The command the environment set for this step."""
        return self.command

    def set_model(self, model: AffineModel) -> None:
        """A model-error failure: the policy has no model."""

    def telemetry(self) -> tuple[float, ...]:
        """The action of this step, in [-1, 1]."""
        return self.action


class _Residual:
    """The controller slot in ``residual`` mode: ``inner``'s command plus the residual the environment sets;
    ``inner``'s telemetry, then the residual (elevator deg, thrust lbf)."""

    def __init__(self, inner: Controller, name: str) -> None:
        self.inner, self.name = inner, name
        self.entry = inner.name
        self.moved = False  # whether a residual other than zero was ever set
        self.telemetry_names: tuple[str, ...] = (*inner.telemetry_names, "residual_elevator_deg",
                                                 "residual_thrust_lbf")
        self.residual = Controls(0.0, 0.0)

    def reset(self, model: AffineModel, observation: Observation) -> None:
        """Reset the shipped controller."""
        self.inner.reset(model, observation)

    def update(self, t: float, obs: Observation, ref: Reference, dt: float) -> Controls:
        """The shipped controller's command plus the residual."""
        cmd = self.inner.update(t, obs, ref, dt)
        return Controls(cmd.elevator + self.residual.elevator, cmd.thrust + self.residual.thrust)

    def set_model(self, model: AffineModel) -> None:
        """A model-error failure reaches the shipped controller."""
        self.inner.set_model(model)

    def telemetry(self) -> tuple[float, ...]:
        """The shipped controller's telemetry, then the residual."""
        return (*self.inner.telemetry(), math.degrees(self.residual.elevator), self.residual.thrust)


class HarnessEnv(gymnasium.Env):
    """A scenario as a Gymnasium environment (module docstring; docs/gym.md).

    Parameters
    ----------
    scenario : a loaded :class:`~harness.scenario.Scenario`, a scenario file, or a shipped scenario's name
    plant : ``"analytic"`` or ``"jsbsim"``; default the scenario's ``plant``
    action : ``"direct"`` (the policy commands elevator and thrust) or ``"residual"`` (it adds to ``controller``'s)
    controller : with ``action="residual"``, the shipped controller entry (``ndi``, ``snac_ndi+abc``...);
        default the scenario's first controller. Not taken with ``action="direct"``.
    reward : ``reward(transition) -> float`` (:class:`Transition`); default :func:`tracking_reward`
    residual_scale : with ``action="residual"``, the residual at +-1 as a fraction of each actuator's half-travel

    ``reset(seed=s)`` flies the scenario with ``seed: s`` (its sensor noise and turbulence), so ``reset(seed=
    env.scenario.seed)`` flies the episode ``harness run`` flies; ``reset()`` draws the seed from the
    environment's generator. ``reset(options={"scenario": sc})`` changes the scenario (a campaign's sample).
    ``terminated`` is the run ending early (it left the envelope, a command was not finite, the plant or the
    controller failed), ``truncated`` its reaching the scenario's ``duration_s``. At either, ``info`` holds the
    judged run: ``status``, ``reason``, ``verdict``, ``verdict_reason``, ``metrics``, ``criteria`` and
    ``costs`` (Jperf, ``jperf_tracking``...), and :attr:`outcome` is it as a
    :class:`~harness.run.ScenarioOutcome` (``harness.verdicts(env.outcome)``, ``harness.write_results``).
    """

    metadata: dict[str, Any] = {"render_modes": []}
    observation_names: tuple[str, ...] = OBSERVATION_NAMES
    action_names: tuple[str, ...] = ACTION_NAMES

    def __init__(self, scenario: Scenario | str | Path, plant: str | None = None, action: str = "direct",
                 controller: str | None = None, reward: Callable[[Transition], float] | None = None,
                 residual_scale: float = 0.1) -> None:
        if action not in ACTIONS:
            raise ValueError(f"action {action!r}: one of {', '.join(ACTIONS)}")
        if action == "direct" and controller is not None:
            raise ValueError("controller: only with action='residual' (direct actions are the commands themselves)")
        if not (residual_scale > 0 and math.isfinite(residual_scale)):
            raise ValueError(f"residual_scale {residual_scale!r}: a positive fraction of the actuators' half-travel")
        if plant is not None:
            plant_entry(plant)  # one line naming the known plants
        self.action_mode, self.plant_kind, self.controller_entry = action, plant, controller
        self.reward_fn = reward or tracking_reward
        self.residual_scale = float(residual_scale)
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(OBSERVATION_NAMES),), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (len(ACTION_NAMES),), np.float32)
        self.outcome: ScenarioOutcome | None = None
        self._plant: Plant | None = None
        self._flight: Flight | None = None
        self._use(scenario)

    # ------------------------------------------------------------------ setup
    def _use(self, scenario: Scenario | str | Path) -> None:
        """Prepare ``scenario`` (trim, reference, model, layer, criteria) and the action's mapping."""
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        setup = prepare_scenario(sc, self.plant_kind)
        if self.action_mode == "residual":
            entry = self.controller_entry or sc.controllers[0]
            registry.build(entry, setup.settings)  # an unknown entry or a missing critic is refused now
        act = setup.aircraft.actuators
        lo = np.array([math.radians(act.elevator_min_deg), act.thrust_min_lbf])
        hi = np.array([math.radians(act.elevator_max_deg), act.thrust_max_lbf])
        self._mid, self._half = (hi + lo) / 2, (hi - lo) / 2
        self.scenario, self._setup = sc, setup

    @property
    def setup(self) -> ScenarioSetup:
        """The scenario's setup on this plant (:func:`harness.run.prepare_scenario`)."""
        return self._setup

    def _controller(self) -> _Policy | _Residual:
        if self.action_mode == "direct":
            return _Policy("policy", self._setup.plant_trim)
        entry = self.controller_entry or self.scenario.controllers[0]
        return _Residual(registry.build(entry, self._setup.settings), f"{entry}+residual")

    def _command(self, a: np.ndarray) -> None:
        ctrl = self._ctrl
        if isinstance(ctrl, _Policy):
            ctrl.command = Controls(*(self._mid + a * self._half))
            ctrl.action = (float(a[0]), float(a[1]))
        else:
            ctrl.residual = Controls(*(a * self.residual_scale * self._half))
            ctrl.moved = ctrl.moved or bool(np.any(a != 0))

    # ------------------------------------------------------------------ the Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode (the class docstring says how ``seed`` and ``options`` act).

        Returns
        -------
        (the first observation, ``{"t_s": 0.0, "seed": the episode's seed}``)
        """
        super().reset(seed=seed)
        options = dict(options or {})
        scenario = options.pop("scenario", None)
        if options:
            raise ValueError(f"reset options: unknown {', '.join(map(repr, options))}; known: 'scenario'")
        if scenario is not None:
            self._use(scenario)
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2 ** 31 - 1))
        setup = self._setup
        if episode_seed != self.scenario.seed:
            sc = scenario_with(self.scenario, seed=episode_seed)
            setup = dataclasses.replace(setup, scenario=sc, layer=scenario_layer(sc, setup.aircraft, setup.model))
        self._episode = setup
        self._close_plant()
        self._plant = plant = make_plant(setup.plant_kind, setup.aircraft, setup.scenario)
        self._ctrl = self._controller()
        sc = setup.scenario
        obs, seen, _ = start(plant, self._ctrl, setup.model, setup.plant_trim, setup.initial, sc.dt_s, setup.layer)
        self._flight = Flight(plant, self._ctrl, setup.plant_trim, obs, seen, setup.reference, sc.duration_s,
                              sc.dt_s, setup.layer)
        self.outcome = None
        return self._observation(), {"t_s": 0.0, "seed": episode_seed}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Fly one control step with ``action`` (clipped to [-1, 1]).

        Returns
        -------
        (observation, reward, terminated, truncated, info): ``info`` has ``t_s``, and at the episode's end the
        judged run (class docstring)
        """
        f = self._flight
        if f is None or f.done:
            raise RuntimeError("step() before reset(), or after the episode ended: call reset()")
        a = np.clip(np.asarray(action, dtype=float).reshape(-1), -1.0, 1.0)
        if a.shape != (len(ACTION_NAMES),):
            raise ValueError(f"action: {len(ACTION_NAMES)} numbers ({', '.join(ACTION_NAMES)}), got shape "
                             f"{np.shape(action)}")
        self._command(a)
        t, before, seen, ref = float(f.t), f.obs, f.seen, f.ref
        going = f.advance()
        after, command = f.obs, f.cmd
        if going and f.k == f.n:
            f.advance()  # the last sample: logged with this action held, never flown (as harness run logs it)
        terminated = f.done and f.status != "ok"
        truncated = f.done and not terminated
        dt = self._episode.scenario.dt_s
        t_after = t + dt if after is not before else t
        tr = Transition(t, dt, before, after, seen, ref, command, self._desired(t), terminated,
                        max(self._episode.scenario.duration_s - t_after, 0.0) if terminated else 0.0)
        reward = float(self.reward_fn(tr))
        info: dict[str, Any] = {"t_s": float(f.t) if going else t_after}
        if f.done:
            info.update(self._judged(f.result()))
        return self._observation(), reward, terminated, truncated, info

    def close(self) -> None:
        """Release the plant (JSBSim's FDM)."""
        self._close_plant()
        self._flight = None

    # ------------------------------------------------------------------ helpers
    def _close_plant(self) -> None:
        if self._plant is not None:
            self._plant.close()
            self._plant = None

    def _desired(self, t: float) -> TrimPoint:
        """The steady state at the command in force at ``t`` (:func:`harness.run.tracking_desired`), or the
        scenario's desired point when a command has no steady state."""
        setup = self._episode
        point = setup.desired
        for t0, p in setup.segments:
            if t0 <= t + 1e-9:
                point = p
        return point

    def _observation(self) -> np.ndarray:
        f = self._flight
        s, c, ref, deg = f.seen.state, f.seen.controls, f.ref, math.degrees
        return np.array([s.U, s.W, deg(s.Q), deg(s.theta), f.seen.Udot, deg(f.seen.Qdot), deg(c.elevator), c.thrust,
                         ref.U, deg(ref.theta), ref.U - s.U, deg(ref.theta - s.theta), f.t], dtype=np.float32)

    def _judged(self, result: RunResult) -> dict[str, Any]:
        """Judge the flown episode as :func:`harness.run.run_scenario` judges a run; its entries of ``info``."""
        setup = self._episode
        if isinstance(self._ctrl, _Residual) and not self._ctrl.moved:
            # the residual stayed zero: the shipped controller's own run, named and judged as such (the stability
            # margins of harness.analysis linearise the controller the run names; a policy has none)
            result.controller = self._ctrl.entry
        setup.judge(result)
        self.outcome = ScenarioOutcome(setup.scenario, setup.plant_trim, setup.desired, [result])
        self._close_plant()
        return {"status": result.status, "reason": result.reason, "verdict": result.verdict,
                "verdict_reason": result.verdict_reason, "metrics": dict(result.metrics),
                "criteria": {k: dict(v) for k, v in result.criteria.items()}, "costs": dict(result.info)}


#: the id :class:`HarnessEnv` is registered under: ``gymnasium.make(ENV_ID, scenario="engine_fail", ...)``
ENV_ID = "harness/Scenario-v0"
gymnasium.register(id=ENV_ID, entry_point="harness.gym:HarnessEnv")
