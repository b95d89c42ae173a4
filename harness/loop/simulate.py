"""The fixed-step closed loop: :func:`simulate` starts a run and chooses the loop that flies it.

The loops below this module share what a run takes and gives (:mod:`harness.loop.records`) and, when
compiled, one control step (:mod:`harness.loop.step`); none imports another. A plant offers a compiled
loop its half of the step through its own ``compiled_view`` (the analytic plant's flies
:mod:`harness.loop.fastloop`, JSBSim's :mod:`harness.loop.jsbloop`), and the controller through
:func:`controllers.compiled.prepare`; a run neither takes, or ``HARNESS_FAST_PATH=0``, flies the Python
loop, :mod:`harness.loop.pyloop`, the reference the compiled loops are tested equal to.

The names a caller imports from here (:class:`RunResult`, :data:`CHANNELS`, :class:`ReferenceSchedule`,
:class:`StepCommand`) are :mod:`harness.loop.records`'s.
"""
from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from aircraft_models.affine import AffineModel
from aircraft_models.analytic import AnalyticView
from aircraft_models.jsbsim.compiled import JSBSimView
from aircraft_models.plant import Plant, PlantError
from aircraft_models.states import LongitudinalState, Observation
from aircraft_models.trim import TrimPoint
from controllers.base import Controller, Reference
from harness.loop import fastloop, jsbloop, pyloop
from harness.loop.records import CHANNELS, ReferenceSchedule, RunResult, StepCommand, run_result

if TYPE_CHECKING:
    from harness.loop.layer import Layer

__all__ = ["CHANNELS", "FAST_PATH_ENV", "ReferenceSchedule", "RunResult", "StepCommand", "simulate", "start"]

#: set to "0" to fly every run through the Python loop (:mod:`harness.loop.pyloop`)
FAST_PATH_ENV = "HARNESS_FAST_PATH"


def simulate(plant: Plant, controller: Controller, model: AffineModel, trim: TrimPoint,
             initial: LongitudinalState, reference: Callable[[float], Reference], duration_s: float, dt_s: float,
             layer: Layer | None = None, progress: Callable[[int], None] | None = None,
             shared: dict | None = None) -> RunResult:
    """Fly ``controller`` on ``plant`` from ``initial`` for ``duration_s`` at a fixed step ``dt_s``.

    The run starts here, the same for every loop: the plant reset at ``trim`` to ``initial``, the layer
    started, the controller reset on ``model``, the failures due at 0 applied. Then a compiled loop flies
    it when the plant has a compiled view and the controller a compiled form (the same kernels, in the
    same order of operations), else the Python loop.

    Parameters
    ----------
    plant : the flight model (:class:`~aircraft_models.plant.Plant`)
    controller : the controller (:class:`~controllers.base.Controller`)
    model : the controllers' model
    trim, initial : the trim the plant is reset at, and the initial state
    reference : the reference at each time (a :class:`ReferenceSchedule`)
    duration_s, dt_s : the run's length and control step, s
    layer : the run's failures, sensors and atmosphere, or None; the log keeps the true state and adds
        the layer's channels (sensed signals, wind)
    progress : called with the steps done since its last call, or None
    shared : a memo kept by the caller over runs of one reference (:func:`harness.loop.step.prepare_run`), or None

    Returns
    -------
    the run's :class:`RunResult`; a plant that fails at the start gives status ``failed`` at t = 0
    """
    compiled = os.environ.get(FAST_PATH_ENV, "1") != "0"
    try:
        obs, seen, view = start(plant, controller, model, trim, initial, dt_s, layer, compiled)
    except PlantError as exc:
        return run_result(controller.name, plant.name, dt_s, 0, {c: np.full(1, np.nan) for c in CHANNELS},
                          {c: np.full(1, np.nan) for c in controller.telemetry_names}, "failed", str(exc))
    if isinstance(view, AnalyticView):
        fp = fastloop.plan(view, plant, controller, reference, duration_s, dt_s, layer, shared)
        if fp is not None:
            return fastloop.result(fp, fastloop.fly_or_submit(fp), controller.name, plant, dt_s, progress)
    elif isinstance(view, JSBSimView):
        jp = jsbloop.plan(view, controller, reference, duration_s, dt_s, layer)
        if jp is not None:
            return jsbloop.fly(jp, plant, controller.name, layer, progress)
    return pyloop.fly(plant, controller, trim, obs, seen, reference, duration_s, dt_s, layer, progress)


def start(plant: Plant, controller: Controller, model: AffineModel, trim: TrimPoint, initial: LongitudinalState,
          dt_s: float, layer: Layer | None = None, compiled: bool = False
          ) -> tuple[Observation, Observation, AnalyticView | JSBSimView | None]:
    """Start a run, the same for every loop (:func:`simulate`, and :class:`harness.gym.HarnessEnv` stepping
    :class:`~harness.loop.pyloop.Flight`): the plant reset at ``trim`` to ``initial``, the layer started, the
    controller reset on ``model`` with what it senses, the failures due at 0 applied.

    Parameters
    ----------
    plant, controller, model, trim, initial, dt_s, layer : as :func:`simulate` takes them
    compiled : take the plant's compiled view (after the layer's start, before the failures due at 0)

    Returns
    -------
    (the plant's observation, what the controller saw of it, the compiled view or None)

    Raises
    ------
    PlantError : the plant failed to start
    """
    view = None
    obs = plant.reset(trim, initial)
    if layer:
        layer.start(plant, dt_s)
    if compiled:
        view = _compiled_view(plant, dt_s)
    seen = layer.sense(0.0, obs) if layer else obs
    controller.reset(model, seen)
    if layer:
        layer.update(0.0, plant, controller)  # failures due at once act from the first step
    return obs, seen, view


def _compiled_view(plant: Plant, dt_s: float) -> AnalyticView | JSBSimView | None:
    """The plant's compiled view, or None: only a class's own (a subclass may step otherwise, and then flies
    the Python loop unless it defines its own view too)."""
    own = vars(type(plant)).get("compiled_view")
    return own(plant, dt_s) if own is not None else None
