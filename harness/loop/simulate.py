"""The fixed-step closed loop: plant, layer, controller, logging.

One function, :func:`simulate`, flies one controller on one plant. The loop knows
neither which plant nor which controller it runs, nor which failures, sensors or
disturbances the :class:`~harness.loop.layer.Layer` holds. Each step: apply what falls
due (failures), sense, command, log, step the plant. A plant step that leaves the
envelope (or a controller producing a non-finite command) ends the run with
status ``diverged``, its time and reason; what was logged up to then is kept.
"""
from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from aircraft_models.affine import AffineModel
from aircraft_models.plant import Plant, PlantError
from aircraft_models.states import Controls, LongitudinalState
from aircraft_models.trim import TrimPoint
from controllers.base import Controller, Reference

if TYPE_CHECKING:
    from harness.loop.layer import Layer

__all__ = ["CHANNELS", "FAST_PATH_ENV", "ReferenceSchedule", "RunResult", "StepCommand", "simulate"]

#: logged channels, in physical display units
CHANNELS = ("U_fps", "W_fps", "Q_dps", "theta_deg", "elevator_deg", "thrust_lbf",
            "elevator_cmd_deg", "thrust_cmd_lbf", "U_ref_fps", "theta_ref_deg", "Udot_fps2", "Qdot_dps2")


#: set to "0" to fly every run through the Python loop below (the compiled fast path of
#: :mod:`harness.loop.fastloop` takes the analytic plant with NDI/SNAC-NDI, :mod:`harness.loop.jsbloop` JSBSim)
FAST_PATH_ENV = "HARNESS_FAST_PATH"


@dataclass(frozen=True)
class StepCommand:
    """A step of ``size`` (ft/s for U, rad for theta) on ``channel`` at ``time_s``."""

    channel: str  # "U" or "theta"
    time_s: float
    size: float


class ReferenceSchedule:
    """Piecewise-constant reference: the trim plus every step that has occurred."""

    def __init__(self, trim: TrimPoint, steps: Sequence[StepCommand] = ()) -> None:
        self.base = Reference(trim.state.U, trim.state.theta)
        self.steps = sorted(steps, key=lambda s: s.time_s)

    def __call__(self, t: float) -> Reference:
        U, th = self.base
        for s in self.steps:
            if s.time_s <= t + 1e-9:
                if s.channel == "U":
                    U += s.size
                else:
                    th += s.size
        return Reference(U, th)

    def final(self) -> Reference:
        """The reference once every step has occurred (the command the run ends on)."""
        return self(math.inf)


@dataclass
class RunResult:
    """Everything one run produced: named channels, status, and the run's identity."""

    controller: str
    plant: str
    t: np.ndarray
    channels: dict[str, np.ndarray]
    telemetry: dict[str, np.ndarray]
    status: str  # "ok" | "diverged" | "failed"
    reason: str = ""
    t_end: float = 0.0
    info: dict = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    criteria: dict[str, dict] = field(default_factory=dict)   # name -> {value, limit, passed, ...}
    verdict: str = ""                                           # "pass" | "fail" once judged

    def cost_signals(self) -> np.ndarray:
        """The signals Eq. 42 scores, as columns: U, W (ft/s), Q (deg/s), theta (deg), elevator (deg), thrust (lbf).

        Returns
        -------
        numpy.ndarray
            Shape (len(t), 6), from :attr:`channels`.
        """
        c = self.channels
        return np.column_stack([c["U_fps"], c["W_fps"], c["Q_dps"], c["theta_deg"], c["elevator_deg"],
                                c["thrust_lbf"]])


def simulate(plant: Plant, controller: Controller, model: AffineModel, trim: TrimPoint,
             initial: LongitudinalState, reference: ReferenceSchedule, duration_s: float, dt_s: float,
             layer: "Layer | None" = None, progress: Callable[[int], None] | None = None) -> RunResult:
    """Fly ``controller`` on ``plant`` from ``initial`` for ``duration_s`` at a fixed step ``dt_s``.

    ``layer`` holds the run's failures, sensors and atmosphere; the log keeps the true
    state and adds the layer's channels (sensed signals, wind). ``progress(n)`` is called
    with the steps done since the last call. A run :func:`harness.loop.fastloop.plan` accepts is
    flown by the compiled loop (same kernels, same order of operations); a JSBSim run
    :func:`harness.loop.jsbloop.plan` accepts, by its loop of property reads, one compiled call
    and the FDM's sub-steps per control step.
    """
    if os.environ.get(FAST_PATH_ENV, "1") != "0":
        from harness.loop.fastloop import fly_or_submit, plan, result

        try:
            fast = plan(plant, controller, model, trim, initial, reference, duration_s, dt_s, layer)
        except PlantError:
            fast = None  # the loop below reports it as it always does
        if fast is not None:
            res = result(fast, fly_or_submit(fast), controller.name, plant, dt_s)
            if progress:
                k = int(round(res.t_end / dt_s))
                progress(fast.n if res.status == "ok" else 500 * (k // 500))
            return res
    n = int(round(duration_s / dt_s))
    t = np.arange(n + 1) * dt_s
    log = np.full((n + 1, len(CHANNELS)), np.nan)
    names = tuple(controller.telemetry_names)
    tel = np.full((n + 1, len(names)), np.nan)
    plant_tel: dict[str, np.ndarray] = {}
    layer_log: dict[str, np.ndarray] = {}
    status, reason, k_end = "ok", "", n
    deg = math.degrees

    def record(k: int, obs, cmd: Controls, ref: Reference) -> None:
        s, c = obs.state, obs.controls
        log[k] = (s.U, s.W, deg(s.Q), deg(s.theta), deg(c.elevator), c.thrust, deg(cmd.elevator), cmd.thrust,
                  ref.U, deg(ref.theta), obs.Udot, deg(obs.Qdot))

    def keep(columns: dict[str, np.ndarray], k: int, values: dict[str, float]) -> None:
        for key, v in values.items():
            column = columns.get(key)
            if column is None:
                column = columns[key] = np.full(n + 1, np.nan)
            column[k] = v

    try:
        obs = plant.reset(trim, initial)
        if layer:
            layer.start(plant, dt_s)
        seen = layer.sense(0.0, obs) if layer else obs
        controller.reset(model, seen)
        if layer:
            layer.update(0.0, plant, controller)  # failures due at once act from the first step
    except PlantError as exc:
        return RunResult(controller.name, plant.name, t[:1], {c: log[:1, i] for i, c in enumerate(CHANNELS)},
                         {c: tel[:1, i] for i, c in enumerate(names)}, "failed", str(exc), 0.0)
    if plant.name == "jsbsim" and os.environ.get(FAST_PATH_ENV, "1") != "0":
        from harness.loop import jsbloop  # the FDM's own loop: property nodes, one compiled call per control step

        jp = jsbloop.plan(plant, controller, reference, duration_s, dt_s, layer)
        if jp is not None:
            return jsbloop.fly(jp, plant, controller.name, layer, progress)
    cmd = Controls(*trim.controls)
    for k in range(n + 1):
        tk = t[k]
        if layer and k > 0:
            try:
                layer.update(tk, plant, controller)
            except PlantError as exc:
                status, reason, k_end = "failed", f"plant failed at t = {tk:.2f} s: {exc}", k - 1
                break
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
            status, reason, k_end = "diverged", f"controller gave a non-finite command at t = {tk:.2f} s", k
            break
        try:
            res = plant.step(cmd, dt_s)
        except PlantError as exc:
            status, reason, k_end = "failed", f"plant failed at t = {tk:.2f} s: {exc}", k
            break
        obs = res.observation
        if res.terminated:
            status, reason, k_end = "diverged", f"t = {t[k + 1]:.2f} s: {res.reason}", k + 1
            record(k + 1, obs, cmd, ref)
            break
        if progress and k % 500 == 499:
            progress(500)
    if progress:
        progress(n % 500 if status == "ok" else 0)
    m = k_end + 1
    channels = {c: log[:m, i] for i, c in enumerate(CHANNELS)}
    channels.update({c: v[:m] for c, v in layer_log.items()})
    channels.update({f"plant_{c}": v[:m] for c, v in plant_tel.items()})
    return RunResult(controller.name, plant.name, t[:m], channels, {c: tel[:m, i] for i, c in enumerate(names)},
                     status, reason, float(t[max(k_end, 0)]))
