"""What every closed loop takes and gives: the reference schedule, the logged channels, the RunResult,
the reasons a run ends and the progress it reports.

The Python loop (:mod:`harness.loop.pyloop`) and both compiled loops (:mod:`harness.loop.fastloop`,
:mod:`harness.loop.jsbloop`) import these; none of them imports another loop, and the choice of
loop is :func:`harness.loop.simulate.simulate`'s, the one module above them.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from aircraft_models.trim import TrimPoint
from controllers.base import Reference

__all__ = ["CHANNELS", "COST_CHANNELS", "PROGRESS_EVERY", "StepCommand", "ReferenceSchedule", "reference_table",
           "RunResult", "run_result", "non_finite_reason", "plant_failed_reason", "left_envelope_reason", "Progress"]

#: logged channels, in physical display units
CHANNELS = ("U_fps", "W_fps", "Q_dps", "theta_deg", "elevator_deg", "thrust_lbf",
            "elevator_cmd_deg", "thrust_cmd_lbf", "U_ref_fps", "theta_ref_deg", "Udot_fps2", "Qdot_dps2")
#: the channels Eq. 42 scores, in its order (:meth:`RunResult.cost_signals`, :func:`harness.judge.cost.jperf`)
COST_CHANNELS = ("U_fps", "W_fps", "Q_dps", "theta_deg", "elevator_deg", "thrust_lbf")
#: steps between two progress reports of a run
PROGRESS_EVERY = 500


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

    def table(self, t: np.ndarray) -> np.ndarray:
        """(U ft/s, theta rad) at every time of ``t``, summed in :meth:`__call__`'s order (the same floats).

        Parameters
        ----------
        t : the step times, s, ascending

        Returns
        -------
        an array (len(t), 2)
        """
        refs = np.empty((len(t), 2))
        refs[:] = tuple(self.base)
        late = np.asarray(t, dtype=float) + 1e-9
        for s in self.steps:  # a step acts from the first time with time_s <= t + 1e-9 on (t ascending)
            refs[int(np.searchsorted(late, s.time_s, "left")):, 0 if s.channel == "U" else 1] += s.size
        return refs


def reference_table(reference: Callable[[float], Reference], t: np.ndarray) -> np.ndarray:
    """(U, theta) of ``reference`` at every time of ``t``: a compiled loop's references.

    Parameters
    ----------
    reference : a :class:`ReferenceSchedule`, or any callable of time giving a Reference
    t : the step times, s

    Returns
    -------
    an array (len(t), 2)
    """
    if type(reference) is ReferenceSchedule:
        return reference.table(t)
    return np.array([tuple(reference(float(tk))) for tk in t], dtype=float)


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
    verdict: str = ""                                # "pass" | "fail" | "undetermined" once judged
    verdict_reason: str = ""                         # why "undetermined" (or the first failure)
    #: the frequency-domain analysis (harness.analysis): ``margins`` per break point, ... (summary.json)
    analysis: dict = field(default_factory=dict)

    def cost_signals(self) -> np.ndarray:
        """The signals Eq. 42 scores, as columns: U, W (ft/s), Q (deg/s), theta (deg), elevator (deg), thrust (lbf).

        Returns
        -------
        numpy.ndarray
            Shape (len(t), 6), from :attr:`channels`.
        """
        return np.column_stack([self.channels[c] for c in COST_CHANNELS])


def run_result(controller: str, plant: str, dt_s: float, k_end: int, channels: Mapping[str, np.ndarray],
               telemetry: Mapping[str, np.ndarray], status: str = "ok", reason: str = "",
               t: np.ndarray | None = None) -> RunResult:
    """The RunResult of a run whose last logged step is ``k_end``: every loop's, built here alone.

    Parameters
    ----------
    controller, plant : the names of the run's controller and plant
    dt_s : the control step, s
    k_end : the last logged step (0 for a run that failed at its start)
    channels, telemetry : full-length logs by channel name (cut here to the logged steps)
    status, reason : how the run ended ("ok", "diverged", "failed") and why
    t : the step times from 0 (``arange * dt_s``) when the caller has them, else made here (the result's are
        then a view of the caller's, shared by the runs that share them)

    Returns
    -------
    the run's :class:`RunResult`, ``t_end`` the time of step ``k_end``
    """
    m = k_end + 1
    t = np.arange(m) * dt_s if t is None else t[:m]
    return RunResult(controller, plant, t, {c: v[:m] for c, v in channels.items()},
                     {c: v[:m] for c, v in telemetry.items()}, status, reason, float(t[max(k_end, 0)]))


def non_finite_reason(t: float) -> str:
    """Why a run ended whose controller gave a non-finite command at ``t`` (s)."""
    return f"controller gave a non-finite command at t = {t:.2f} s"


def plant_failed_reason(t: float, error: object) -> str:
    """Why a run ended whose plant failed (raised, or JSBSim stopped) at the control step of ``t`` (s)."""
    return f"plant failed at t = {t:.2f} s: {error}"


def left_envelope_reason(t: float, violation: str) -> str:
    """Why a run ended whose state left the envelope (``violation``, the plant's words) at ``t`` (s)."""
    return f"t = {t:.2f} s: {violation}"


class Progress:
    """The steps-done reports of one run: :data:`PROGRESS_EVERY` at a time as the run passes them, the
    rest at its end (all of them for a run that ends ``ok``)."""

    def __init__(self, callback: Callable[[int], None] | None, n: int) -> None:
        self.callback, self.n = callback, n

    def due(self, k: int) -> bool:
        """Whether a report falls due once step ``k``'s plant step has ended within the envelope."""
        return self.callback is not None and k % PROGRESS_EVERY == PROGRESS_EVERY - 1

    def passed(self) -> None:
        """The report of a step it was :meth:`due` at, the step kept."""
        self.callback(PROGRESS_EVERY)  # type: ignore[misc]

    def end(self, status: str) -> None:
        """The run ended with ``status``: the steps not yet reported if it completed."""
        if self.callback is not None:
            self.callback(self.n % PROGRESS_EVERY if status == "ok" else 0)

    def flown(self, status: str, steps_passed: int) -> None:
        """A run flown in one call: what :meth:`passed` and :meth:`end` would have reported, in one report.

        Parameters
        ----------
        status : how the run ended
        steps_passed : how many plant steps ended within the envelope (steps 0 .. steps_passed - 1)
        """
        if self.callback is not None:
            self.callback(self.n if status == "ok" else PROGRESS_EVERY * (steps_passed // PROGRESS_EVERY))
