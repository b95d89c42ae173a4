"""Failures: one class per kind, each its own schema entry and how it acts.

A failure acts either on the plant or on the controllers' model, from ``after_s``:

- **plant-side** kinds write into :class:`PlantFaults`, the plant's fault state
  (``act(elapsed_s, faults)``, called every control step while active, so a
  failure may change with time, e.g. ``thrust_ramp``). Several entries compose:
  scales multiply, offsets add, the lowest rate limit wins.
- **model-side** kinds (``*_estimate``) change the aircraft data the controllers'
  model is built from (``estimate(aircraft)``); the plant is untouched.

Adding a kind is one class here plus its entry in :data:`FailureSpec`; the
simulation loop only sees :class:`FailureSchedule`.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .aircraft import AircraftData

__all__ = ["ClAlphaEstimate", "ClAlphaTrue", "CmAlphaEstimate", "CmAlphaTrue", "CmQEstimate", "CmQTrue",
           "ElevatorOffset", "ElevatorRateLimit", "ElevatorScale", "ElevatorStuck", "EngineOut", "FAILURE_CLASSES",
           "FAILURE_KINDS", "FailureSchedule", "HEALTHY", "IyyEstimate", "IyyTrue", "MassEstimate", "MassTrue",
           "PlantFaults", "ThrustRamp", "ThrustScale"]


@dataclass(frozen=True)
class PlantFaults:
    """The plant's fault state (all healthy by default). Angles in rad, rates in rad/s."""

    thrust_scale: float = 1.0  # net thrust on the airframe / engine thrust
    elevator_scale: float = 1.0  # elevator aerodynamic effectiveness
    elevator_stuck: bool = False  # surface held ...
    elevator_stuck_rad: float | None = None  # ... here, or where it was when it stuck (None)
    elevator_rate_limit_rad_s: float = math.inf  # an extra, lower rate limit on the surface
    elevator_offset_rad: float = 0.0  # bias added to the surface position
    cm_alpha_scale: float = 1.0  # true Cm_alpha
    cl_alpha_scale: float = 1.0  # true CL_alpha
    cm_q_scale: float = 1.0  # true Cm_q
    mass_scale: float = 1.0  # true mass
    iyy_scale: float = 1.0  # true pitch inertia

    def changed(self) -> tuple[str, ...]:
        """Names of the fields that differ from healthy."""
        healthy = PlantFaults()
        return tuple(f.name for f in fields(self) if getattr(self, f.name) != getattr(healthy, f.name))


HEALTHY = PlantFaults()


class _Failure(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)  # strict: "0.5" is not a number

    after_s: Annotated[float, Field(ge=0, description="onset time, s")] = 0.0
    #: True if the failure acts on the controllers' model, not the plant
    on_model: ClassVar[bool] = False
    #: True if its effect changes with time after onset (``act`` is then called every step)
    timed: ClassVar[bool] = False

    def act(self, elapsed_s: float, faults: PlantFaults) -> PlantFaults:
        """The plant's fault state ``elapsed_s`` after onset, starting from ``faults``."""
        return faults

    def estimate(self, aircraft: AircraftData) -> AircraftData:
        """The aircraft data of the controllers' model with this error."""
        return aircraft


class _Scale(_Failure):
    factor: Annotated[float, Field(ge=0, le=10, description="multiplies the healthy value")]


class ThrustScale(_Scale):
    """The net thrust is ``factor`` times the engine's."""

    kind: Literal["thrust_scale"]

    def act(self, elapsed_s, faults):
        """Thrust times ``factor``."""
        return replace(faults, thrust_scale=faults.thrust_scale * self.factor)


class ThrustRamp(_Scale):
    """The net thrust falls linearly from the engine's to ``factor`` times it over ``duration_s``."""

    kind: Literal["thrust_ramp"]
    duration_s: Annotated[float, Field(gt=0, description="length of the ramp, s")]
    timed: ClassVar[bool] = True

    def act(self, elapsed_s, faults):
        """Thrust scaled from 1 to ``factor`` linearly over ``duration_s`` after onset."""
        frac = min(max(elapsed_s / self.duration_s, 0.0), 1.0)
        return replace(faults, thrust_scale=faults.thrust_scale * (1.0 + (self.factor - 1.0) * frac))


class EngineOut(_Failure):
    """No net thrust from ``after_s`` on."""

    kind: Literal["engine_out"]

    def act(self, elapsed_s, faults):
        """No thrust."""
        return replace(faults, thrust_scale=0.0)


class ElevatorScale(_Scale):
    """The elevator's aerodynamic effect is ``factor`` times the healthy one."""

    kind: Literal["elevator_scale"]

    def act(self, elapsed_s, faults):
        """The elevator's effectiveness times ``factor``."""
        return replace(faults, elevator_scale=faults.elevator_scale * self.factor)


class ElevatorStuck(_Failure):
    """The surface stays where it is at ``after_s`` (or moves to ``position_deg`` and stays)."""

    kind: Literal["elevator_stuck"]
    position_deg: float | None = Field(None, ge=-45, le=45, description="stuck position, deg (default: where it is)")

    def act(self, elapsed_s, faults):
        """The elevator stuck (at ``position_deg``, or where it is)."""
        pos = None if self.position_deg is None else math.radians(self.position_deg)
        return replace(faults, elevator_stuck=True, elevator_stuck_rad=pos)


class ElevatorRateLimit(_Failure):
    """The surface moves at most ``rate_dps`` (when lower than the healthy limit)."""

    kind: Literal["elevator_rate_limit"]
    rate_dps: Annotated[float, Field(gt=0, description="rate limit, deg/s")]

    def act(self, elapsed_s, faults):
        """The elevator's rate limit lowered to ``rate_dps``."""
        return replace(faults, elevator_rate_limit_rad_s=min(faults.elevator_rate_limit_rad_s,
                                                              math.radians(self.rate_dps)))


class ElevatorOffset(_Failure):
    """The surface sits ``offset_deg`` away from where the servo puts it."""

    kind: Literal["elevator_offset"]
    offset_deg: Annotated[float, Field(ge=-30, le=30, description="surface bias, deg (trailing edge down +)")]

    def act(self, elapsed_s, faults):
        """The elevator offset by ``offset_deg``."""
        return replace(faults, elevator_offset_rad=faults.elevator_offset_rad + math.radians(self.offset_deg))


class _ModelError(_Failure):
    factor: Annotated[float, Field(ge=-10, le=10, description="multiplies the value")]


_POSITIVE = Annotated[float, Field(gt=0, le=10, description="multiplies the value (a mass or inertia: > 0)")]


def _kind(kind: str, doc: str, positive: bool, **namespace) -> type[_ModelError]:
    ann: dict = {"kind": Literal[kind]}
    if positive:
        ann["factor"] = _POSITIVE
    name = "".join(p.capitalize() for p in kind.split("_"))
    return type(name, (_ModelError,), {"__doc__": doc, "__annotations__": ann, "__module__": __name__, **namespace})


def _true(kind: str, fault_field: str, what: str, positive: bool = False) -> type[_ModelError]:
    """A ``<name>_true`` kind: the plant's ``fault_field`` is multiplied by ``factor``."""

    def act(self, elapsed_s, faults):
        return replace(faults, **{fault_field: getattr(faults, fault_field) * self.factor})

    return _kind(kind, f"The plant's {what} is ``factor`` times the healthy one.", positive, act=act)


def _estimate(kind: str, change, what: str, positive: bool = False) -> type[_ModelError]:
    """A ``<name>_estimate`` kind: ``change(aircraft, factor)`` is the controllers' aircraft data."""

    def estimate(self, aircraft):
        return change(aircraft, self.factor)

    return _kind(kind, f"The controllers' model has ``factor`` times the {what}.", positive,
                 estimate=estimate, on_model=True)


def _aero(name: str):
    return lambda ac, f: ac.with_aero(**{name: f * getattr(ac.aero, name)})


def _mass(name: str):
    return lambda ac, f: ac.model_copy(update={"mass": ac.mass.model_copy(update={name: f * getattr(ac.mass, name)})})


CmAlphaTrue = _true("cm_alpha_true", "cm_alpha_scale", "Cm_alpha")
ClAlphaTrue = _true("cl_alpha_true", "cl_alpha_scale", "CL_alpha")
CmQTrue = _true("cm_q_true", "cm_q_scale", "Cm_q")
MassTrue = _true("mass_true", "mass_scale", "mass", positive=True)
IyyTrue = _true("iyy_true", "iyy_scale", "pitch inertia Iyy", positive=True)
CmAlphaEstimate = _estimate("cm_alpha_estimate", _aero("Cm_alpha"), "Cm_alpha")
ClAlphaEstimate = _estimate("cl_alpha_estimate", _aero("CL_alpha"), "CL_alpha")
CmQEstimate = _estimate("cm_q_estimate", _aero("Cm_q"), "Cm_q")
MassEstimate = _estimate("mass_estimate", _mass("weight_lbf"), "mass", positive=True)
IyyEstimate = _estimate("iyy_estimate", _mass("iyy_slugft2"), "pitch inertia Iyy", positive=True)

#: every failure kind, discriminated on ``kind``
FAILURE_CLASSES: tuple[type[_Failure], ...] = (
    ThrustScale, ThrustRamp, EngineOut, ElevatorScale, ElevatorStuck, ElevatorRateLimit, ElevatorOffset,
    CmAlphaTrue, CmAlphaEstimate, ClAlphaTrue, ClAlphaEstimate, CmQTrue, CmQEstimate,
    MassTrue, MassEstimate, IyyTrue, IyyEstimate)
if TYPE_CHECKING:  # a union built at run time: the type checker sees any failure
    FailureSpec = Any
else:
    FailureSpec = Annotated[Union[tuple(FAILURE_CLASSES)], Field(discriminator="kind")]  # noqa: UP007
FAILURE_KINDS: tuple[str, ...] = tuple(c.model_fields["kind"].annotation.__args__[0] for c in FAILURE_CLASSES)


class FailureSchedule:
    """The failures of one run, in onset order: what the plant and the controllers' model are at ``t``.

    ``update(t)`` returns ``(faults, aircraft)``: the plant's new :class:`PlantFaults` if they
    changed since the last call, else None; the controllers' new aircraft data if a model error
    fell due, else None. :meth:`next_due_step` says at which step of a run ``update`` next has
    something to apply: every loop applies failures at those steps only.
    """

    def __init__(self, failures: Sequence[_Failure], aircraft: AircraftData) -> None:
        self.failures = sorted(failures, key=lambda f: f.after_s)
        self.aircraft = aircraft
        self._faults = HEALTHY
        self._n_due = 0  # failures due so far
        self._timed = False  # a due failure changes with time

    def next_due_step(self, t: np.ndarray, k: int) -> int:
        """The first step from ``k`` on at which :meth:`update` may return something new.

        Parameters
        ----------
        t : the run's step times, s (ascending)
        k : the first step to consider

        Returns
        -------
        ``k`` while a due failure changes with time, else the step of the next onset
        (``len(t)``: nothing more in the run)
        """
        if self._timed:
            return k
        if self._n_due >= len(self.failures):
            return len(t)
        return max(k, int(np.searchsorted(t + 1e-9, self.failures[self._n_due].after_s)))

    def update(self, t: float) -> tuple[PlantFaults | None, AircraftData | None]:
        """What changed by ``t``: (the plant's new faults, or None; the controllers' new aircraft data, or None)."""
        n = self._n_due
        while n < len(self.failures) and self.failures[n].after_s <= t + 1e-9:
            n += 1
        if n == self._n_due and not self._timed:
            return None, None  # nothing new: the common case, kept cheap
        due = self.failures[:n]
        new_model = None
        if any(f.on_model for f in due[self._n_due:]):
            ac = self.aircraft
            for f in due:
                if f.on_model:
                    ac = f.estimate(ac)
            new_model = ac
        self._n_due = n
        self._timed = any(f.timed for f in due)
        faults = HEALTHY
        for f in due:
            if not f.on_model:
                faults = f.act(t - f.after_s, faults)
        new_faults = faults if faults != self._faults else None
        self._faults = faults
        return new_faults, new_model
