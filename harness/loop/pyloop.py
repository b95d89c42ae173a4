"""The closed loop in Python: the reference every compiled loop is tested equal to, and the loop of any
plant or controller without a compiled form.

:func:`fly` flies a started run (:func:`harness.loop.simulate.simulate` resets the plant, starts the
layer, resets the controller and applies the failures due at the start) to its end. It knows neither
which plant nor which controller it runs, nor which failures, sensors or disturbances the
:class:`~harness.loop.layer.Layer` holds. Each step: apply what falls due (failures, at the steps the
layer names), sense, command, log, step the plant. A plant step that leaves the envelope (or a
controller producing a non-finite command) ends the run with status ``diverged``, its time and
reason; what was logged up to then is kept.

The loop is a :class:`Flight`, one :meth:`Flight.advance` a control step, so that a caller may act between
two steps (:class:`harness.gym.HarnessEnv` sets its policy's command there); :func:`fly` advances it to the end.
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

__all__ = ["Flight", "channel_row", "fly"]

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
    flight = Flight(plant, controller, trim, obs, seen, reference, duration_s, dt_s, layer, progress)
    while flight.advance():
        pass
    return flight.result()


def channel_row(obs: Observation, cmd: Controls, ref: Reference) -> tuple[float, ...]:
    """One step of :data:`~harness.loop.records.CHANNELS` (display units): the plant's observation ``obs``,
    the command ``cmd`` and the reference ``ref`` in force."""
    s, c, deg = obs.state, obs.controls, math.degrees
    return (s.U, s.W, deg(s.Q), deg(s.theta), deg(c.elevator), c.thrust, deg(cmd.elevator), cmd.thrust,
            ref.U, deg(ref.theta), obs.Udot, deg(obs.Qdot))


class Flight:
    """A started run (the arguments of :func:`fly`), flown one control step per :meth:`advance`.

    Between two steps it holds step ``k`` (time ``t``) before its command: ``obs`` the plant's observation,
    ``seen`` what the controller senses of it (the failures due at ``t`` applied), ``ref`` the reference
    in force. Once the run has ended (``done``), ``status`` and ``reason`` say how, ``obs`` is the last
    logged observation, and :meth:`result` is the run's :class:`~harness.loop.records.RunResult`.
    """

    def __init__(self, plant: Plant, controller: Controller, trim: TrimPoint, obs: Observation, seen: Observation,
                 reference: Callable[[float], Reference], duration_s: float, dt_s: float, layer: Layer | None = None,
                 progress: Callable[[int], None] | None = None) -> None:
        self.plant, self.controller, self.reference, self.dt_s, self.layer = plant, controller, reference, dt_s, layer
        self.n = n = int(round(duration_s / dt_s))
        self.times = np.arange(n + 1) * dt_s
        self.log = np.full((n + 1, len(CHANNELS)), np.nan)
        self.names = tuple(controller.telemetry_names)
        self.tel = np.full((n + 1, len(self.names)), np.nan)
        self.plant_tel: dict[str, np.ndarray] = {}
        self.layer_log: dict[str, np.ndarray] = {}
        self.status, self.reason, self.k_end = "ok", "", n
        self.done = False
        self.ticks = Progress(progress, n)
        self.cmd = Controls(*trim.controls)
        self.k, self.t, self.obs, self.seen = 0, 0.0, obs, seen
        self.ref = reference(0.0)
        self.k_due = layer.next_failure_step(self.times, 1) if layer else n + 1

    def _record(self, k: int, obs: Observation, cmd: Controls, ref: Reference) -> None:
        self.log[k] = channel_row(obs, cmd, ref)

    def _keep(self, columns: dict[str, np.ndarray], k: int, values: dict[str, float]) -> None:
        for key, v in values.items():
            column = columns.get(key)
            if column is None:
                column = columns[key] = np.full(self.n + 1, np.nan)
            column[k] = v

    def _end(self, status: str, reason: str, k_end: int) -> bool:
        self.status, self.reason, self.k_end, self.done = status, reason, k_end, True
        self.ticks.end(status)
        return False

    def advance(self) -> bool:
        """Fly step ``k``: the controller's command on what it senses, the log, the plant's step, then the
        failures falling due at the next step and what the controller senses there.

        Returns
        -------
        True while the run goes on (the next step held), False once it has ended (its last step logged)
        """
        if self.done:
            return False
        k, tk, plant, controller, layer, dt_s = self.k, self.t, self.plant, self.controller, self.layer, self.dt_s
        obs, ref = self.obs, self.ref
        try:
            cmd = self.cmd = controller.update(tk, self.seen, ref, dt_s)
        except (ArithmeticError, ValueError, RuntimeError) as exc:
            if k == 0:  # the run's start logged, with the trim's controls, so its result has a first step
                self._record(0, obs, self.cmd, ref)
            return self._end("failed", f"controller raised at t = {tk:.2f} s: {type(exc).__name__}: {exc}",
                             max(k - 1, 0))
        self._record(k, obs, cmd, ref)
        self.tel[k] = controller.telemetry()
        self._keep(self.plant_tel, k, plant.telemetry())
        if layer:
            self._keep(self.layer_log, k, layer.record(plant))
        if k == self.n:
            return self._end("ok", "", k)
        if not (math.isfinite(cmd.elevator) and math.isfinite(cmd.thrust)):
            return self._end("diverged", non_finite_reason(tk), k)
        try:
            res = plant.step(cmd, dt_s)
        except PlantError as exc:
            return self._end("failed", plant_failed_reason(tk, exc), k)
        self.obs = obs = res.observation
        if res.terminated:
            self._record(k + 1, obs, cmd, ref)
            return self._end("diverged", left_envelope_reason(self.times[k + 1], res.reason), k + 1)
        if self.ticks.due(k):
            self.ticks.passed()
        self.k = k = k + 1
        self.t = tk = self.times[k]
        if layer:
            if k == self.k_due:
                try:
                    layer.update(tk, plant, controller)
                except PlantError as exc:
                    return self._end("failed", plant_failed_reason(tk, exc), k - 1)
                self.k_due = layer.next_failure_step(self.times, k + 1)
            self.seen = layer.sense(tk, obs)
        else:
            self.seen = obs
        self.ref = self.reference(tk)
        return True

    def result(self) -> RunResult:
        """The run's :class:`~harness.loop.records.RunResult` (the steps logged so far, for a run not ended)."""
        channels = {c: self.log[:, i] for i, c in enumerate(CHANNELS)}
        channels.update(self.layer_log)
        channels.update({f"plant_{c}": v for c, v in self.plant_tel.items()})
        k_end = self.k_end if self.done else self.k - 1
        return run_result(self.controller.name, self.plant.name, self.dt_s, k_end, channels,
                          {c: self.tel[:, i] for i, c in enumerate(self.names)}, self.status, self.reason)
