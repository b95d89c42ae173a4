"""The plant interface every flight model implements (analytic 3-DOF, JSBSim).

The simulation loop only ever sees this protocol: it trims, resets, steps with a
commanded elevator (rad) and thrust (lbf), and reads back an :class:`Observation`.
Failures reach the plant as one :class:`~aircraft_models.failures.PlantFaults`
record and the atmosphere as one :class:`~aircraft_models.wind.AtmosphereSpec`;
the controller never sees either except through the sensed states.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from .jit import kernel
from .states import Controls, LongitudinalState, Observation
from .trim import TrimPoint

if TYPE_CHECKING:
    import numpy as np

    from .aircraft import EnvelopeData
    from .failures import PlantFaults
    from .wind import AtmosphereSpec

__all__ = ["Envelope", "Plant", "PlantError", "StepResult", "violation_kernel"]


@dataclass(frozen=True)
class StepResult:
    """One plant step. ``terminated`` means the physics left the sane envelope (or broke)."""

    observation: Observation
    terminated: bool = False
    reason: str = ""


@kernel
def violation_kernel(limits, U, W, Q, theta):
    """Which bound of the envelope ``limits`` (V min, V max, alpha max deg, theta max deg, q max deg/s)
    the state breaks: 0 none, 1 non-finite, 2 airspeed, 3 angle of attack, 4 pitch angle, 5 pitch rate."""
    if not (math.isfinite(U) and math.isfinite(W) and math.isfinite(Q) and math.isfinite(theta)):
        return 1
    V = math.hypot(U, W)
    if not limits[0] <= V <= limits[1]:
        return 2
    if abs(math.degrees(math.atan2(W, U))) > limits[2]:
        return 3
    if abs(math.degrees(theta)) > limits[3]:
        return 4
    if abs(math.degrees(Q)) > limits[4]:
        return 5
    return 0


@dataclass(frozen=True)
class Envelope:
    """A sane flight envelope; leaving it ends a run as ``diverged``. Its numbers are the aircraft's
    (``envelope:`` of its data file, :class:`~aircraft_models.aircraft.EnvelopeData`)."""

    airspeed_min_fps: float
    airspeed_max_fps: float
    alpha_max_deg: float
    theta_max_deg: float
    q_max_dps: float

    def __post_init__(self) -> None:
        # bounds of a cheap test that is true only well inside (by 1e-9 relative): the exact test
        # below then runs only near an edge, so the answer is the exact test's everywhere
        inner = 1.0 - 1e-9
        a = math.radians(self.alpha_max_deg) * inner
        fast = ((self.airspeed_min_fps / inner) ** 2, (self.airspeed_max_fps * inner) ** 2,
                math.tan(a) if a < 0.5 * math.pi else math.inf,
                math.radians(self.theta_max_deg) * inner, math.radians(self.q_max_dps) * inner)
        object.__setattr__(self, "_fast", fast)

    _fast: tuple[float, float, float, float, float] = field(init=False, repr=False, compare=False)

    @classmethod
    def from_data(cls, data: "EnvelopeData") -> "Envelope":
        """The envelope of an aircraft's data file (its ``envelope:``)."""
        return cls(data.airspeed_min_fps, data.airspeed_max_fps, data.alpha_max_deg, data.theta_max_deg,
                   data.q_max_dps)

    def violation(self, s: LongitudinalState) -> str:
        """Empty string inside the envelope, else the reason (:func:`violation_kernel`)."""
        U, W, Q, th = (float(v) for v in s)
        v2min, v2max, tan_a, th_max, q_max = self._fast
        V2 = U * U + W * W  # NaN and inf fail every comparison below: the exact test names them
        if v2min < V2 < v2max and U > 0.0 and -tan_a * U < W < tan_a * U and -th_max < th < th_max \
                and -q_max < Q < q_max:
            return ""  # well inside: the exact test only near an edge
        code = violation_kernel(self.limits, U, W, Q, th)
        if code == 0:
            return ""
        if code == 1:
            return f"non-finite state {tuple(s)}"
        if code == 2:
            return f"airspeed {math.hypot(U, W):.1f} ft/s outside [{self.airspeed_min_fps}, {self.airspeed_max_fps}]"
        if code == 3:
            return f"angle of attack {math.degrees(math.atan2(W, U)):.1f} deg beyond {self.alpha_max_deg}"
        if code == 4:
            return f"pitch angle {math.degrees(th):.1f} deg beyond {self.theta_max_deg}"
        return f"pitch rate {math.degrees(Q):.1f} deg/s beyond {self.q_max_dps}"

    @property
    def limits(self) -> tuple[float, float, float, float, float]:
        """The bounds as :func:`violation_kernel` takes them: V min, V max (ft/s), alpha and theta max (deg),
        q max (deg/s)."""
        return (float(self.airspeed_min_fps), float(self.airspeed_max_fps), float(self.alpha_max_deg),
                float(self.theta_max_deg), float(self.q_max_dps))


class PlantError(RuntimeError):
    """A plant could not be built, trimmed or stepped (JSBSim raising, a bad property...)."""


@runtime_checkable
class Plant(Protocol):
    """What the simulation loop needs from a flight model."""

    name: str

    def trim(self, airspeed_fps: float, altitude_ft: float) -> TrimPoint:
        """Level-flight trim; raises :class:`~aircraft_models.trim.TrimError`."""

    def reset(self, trim: TrimPoint, initial: LongitudinalState) -> Observation:
        """Start a run from ``initial`` with the controls (and actuators) at ``trim``."""

    def step(self, command: Controls, dt: float) -> StepResult:
        """Advance ``dt`` seconds holding the elevator (rad) and thrust (lbf) command."""

    def set_faults(self, faults: "PlantFaults") -> None:
        """Put the plant in the fault state ``faults`` (from now until the next call)."""

    def set_atmosphere(self, spec: "AtmosphereSpec", airspeed_fps: float, altitude_ft: float, dt_s: float,
                       seed: "np.random.SeedSequence") -> None:
        """Fly the rest of the run (after :meth:`reset`) in this atmosphere; random parts seeded by ``seed``."""

    def wind_body(self) -> tuple[float, float]:
        """The body-axis wind (u, w), ft/s, acting over the last step."""

    def telemetry(self) -> dict[str, float]:
        """Extra plant channels worth logging after each step (may be empty)."""

    def close(self) -> None:
        """Release resources."""
