"""The closed loop in Python: the reference every compiled loop is tested equal to, and the loop of any
plant or controller without a compiled form.

:func:`fly` flies a started run (:func:`harness.loop.simulate.simulate` resets the plant, starts the
layer, resets the controller and applies the failures due at the start) to its end. It knows neither
which plant nor which controller it runs, nor which failures, sensors or disturbances the
:class:`~harness.loop.layer.Layer` holds. Each step: apply what falls due (failures, at the steps the
layer names), sense, command, log, step the plant. A plant step that leaves the envelope (or a
controller producing a non-finite command) ends the run with status ``diverged``, its time and
reason; what was logged up to then is kept.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from aircraft_models.plant import Plant, PlantError
from aircraft_models.states import Controls, Observation
from aircraft_models.trim import TrimPoint
from controllers.base import Controller, Reference
from harness.loop.records import (
    CHANNELS,
    Progress,
    RunResult,
    left_envelope_reason,
    non_finite_reason,
    plant_failed_reason,
    run_result,
)

if TYPE_CHECKING:
    from harness.loop.layer import Layer


def fly(plant: Plant, controller: Controller, trim: TrimPoint, obs: Observation, seen: Observation,
        reference: Callable[[float], Reference], duration_s: float, dt_s: float, layer: Layer | None = None,
        progress: Callable[[int], None] | None = None) -> RunResult:
    """Fly a started run from its first step to its end at a fixed step ``dt_s``.

    Parameters
    ----------
    plant, controller : reset, the failures due at the start applied
    trim : the trim the plant was reset at (the command before the first is its controls)
    obs, seen : the plant's observation at the start, and what the controller saw of it
    reference : the reference at each time (a :class:`~harness.loop.records.ReferenceSchedule`)
    duration_s, dt_s : the run's length and control step, s
    layer : the run's failures, sensors and atmosphere, started; or None
    progress : called with the steps done since its last call, or None

    Returns
    -------
    the :class:`~harness.loop.records.RunResult`: the true state logged, with the layer's channels (sensed
    signals, wind) and the plant's telemetry (``plant_*``)
    """
    n = int(round(duration_s / dt_s))
    t = np.arange(n + 1) * dt_s
    log = np.full((n + 1, len(CHANNELS)), np.nan)
    names = tuple(controller.telemetry_names)
    tel = np.full((n + 1, len(names)), np.nan)
    plant_tel: dict[str, np.ndarray] = {}
    layer_log: dict[str, np.ndarray] = {}
    status, reason, k_end = "ok", "", n
    ticks = Progress(progress, n)
    deg = math.degrees

    def record(k: int, obs: Observation, cmd: Controls, ref: Reference) -> None:
        s, c = obs.state, obs.controls
        log[k] = (s.U, s.W, deg(s.Q), deg(s.theta), deg(c.elevator), c.thrust, deg(cmd.elevator), cmd.thrust,
                  ref.U, deg(ref.theta), obs.Udot, deg(obs.Qdot))

    def keep(columns: dict[str, np.ndarray], k: int, values: dict[str, float]) -> None:
        for key, v in values.items():
            column = columns.get(key)
            if column is None:
                column = columns[key] = np.full(n + 1, np.nan)
            column[k] = v

    cmd = Controls(*trim.controls)
    k_due = layer.next_failure_step(t, 1) if layer else n + 1
    for k in range(n + 1):
        tk = t[k]
        if layer and k > 0:
            if k == k_due:
                try:
                    layer.update(tk, plant, controller)
                except PlantError as exc:
                    status, reason, k_end = "failed", plant_failed_reason(tk, exc), k - 1
                    break
                k_due = layer.next_failure_step(t, k + 1)
            seen = layer.sense(tk, obs)
        elif k > 0:
            seen = obs
        ref = reference(tk)
        try:
            cmd = controller.update(tk, seen, ref, dt_s)
        except (ArithmeticError, ValueError, RuntimeError) as exc:
            status, reason, k_end = "failed", f"controller raised at t = {tk:.2f} s: {type(exc).__name__}: {exc}", k - 1
            break
        record(k, obs, cmd, ref)
        tel[k] = controller.telemetry()
        keep(plant_tel, k, plant.telemetry())
        if layer:
            keep(layer_log, k, layer.record(plant))
        if k == n:
            break
        if not (math.isfinite(cmd.elevator) and math.isfinite(cmd.thrust)):
            status, reason, k_end = "diverged", non_finite_reason(tk), k
            break
        try:
            res = plant.step(cmd, dt_s)
        except PlantError as exc:
            status, reason, k_end = "failed", plant_failed_reason(tk, exc), k
            break
        obs = res.observation
        if res.terminated:
            status, reason, k_end = "diverged", left_envelope_reason(t[k + 1], res.reason), k + 1
            record(k + 1, obs, cmd, ref)
            break
        if ticks.due(k):
            ticks.passed()
    ticks.end(status)
    channels = {c: log[:, i] for i, c in enumerate(CHANNELS)}
    channels.update(layer_log)
    channels.update({f"plant_{c}": v for c, v in plant_tel.items()})
    return run_result(controller.name, plant.name, dt_s, k_end, channels, {c: tel[:, i] for i, c in enumerate(names)},
                      status, reason)
