"""Scenario files: a frozen pydantic schema for the YAML a user writes.

Unknown keys, missing keys, wrong types, non-physical numbers, unknown
controllers, aircraft or failure kinds are all refused with a
:class:`ScenarioError` that names the file and the field.
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from aircraft_models.aircraft import AircraftDataError, load_aircraft
from controllers import registry

FailureKind = Literal["thrust_scale", "elevator_scale", "cm_alpha_estimate", "cm_alpha_true"]


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class TrimSpec(_Model):
    airspeed_fps: Annotated[float, Field(gt=0, description="true airspeed, ft/s")]
    altitude_ft: Annotated[float, Field(ge=-1000, le=36000, description="pressure altitude, ft")]


class InitialOffset(_Model):
    """Deviation of the initial state from trim, physical units."""

    U_fps: float = 0.0
    W_fps: float = 0.0
    Q_dps: float = 0.0
    theta_deg: float = 0.0


class CommandStep(_Model):
    channel: Literal["U", "theta"] = Field(description="forward velocity (ft/s) or pitch angle (deg)")
    time_s: Annotated[float, Field(ge=0)]
    size: float = Field(description="step size: ft/s for U, deg for theta")


class GainsSpec(_Model):
    """NDI gains (Eqs. 20, 23); SNAC-NDI's initial gains."""

    ku: Annotated[float, Field(gt=0)] = 0.2
    kq: Annotated[float, Field(gt=0)] = 1.0
    ktheta: Annotated[float, Field(gt=0)] = 2.0


class NDISpec(_Model):
    inverse: Literal["exact", "approximate"] = Field(
        "exact", description="exact inversion of Eq. (6) (Eqs. 22, 25) or the approximate Eq. (33)")
    pitch_rate_feedback: Literal["eq23", "eq34"] = Field(
        "eq34", description="kq multiplies x3 = Q/Q_max (Eq. 34) or dy2/dt = Q/theta_max (Eq. 23)")


class AdaptationSpec(_Model):
    """Adaptive bias corrector of Eqs. (38)-(39), used by controllers listed with '+abc'."""

    learning_rate_velocity: Annotated[float, Field(ge=0)] = 0.01
    learning_rate_pitch: Annotated[float, Field(ge=0)] = 0.13
    sigma: Annotated[float, Field(ge=0)] = 1e-4


class SNACNDISpec(_Model):
    """Online gain selection of SNAC-NDI, Eqs. (28)-(32)."""

    r1: Annotated[float, Field(gt=0, description="weight on matching the SNAC output dynamics")] = 10.0
    r2: Annotated[float, Field(gt=0, description="weight on the change of the gains")] = 1.0
    max_gain_change: Annotated[float, Field(gt=0, description="largest accepted gain change per control step")] = 0.5


class FailureSpec(_Model):
    """``factor`` multiplies the engine thrust, the elevator's effect, or Cm_alpha (true or
    the controllers' estimate) from ``after_s`` on."""

    kind: FailureKind
    factor: Annotated[float, Field(ge=-10, le=10)]
    after_s: Annotated[float, Field(ge=0)] = 0.0

    @model_validator(mode="after")
    def _scale_not_negative(self) -> "FailureSpec":
        if self.kind in ("thrust_scale", "elevator_scale") and self.factor < 0:
            raise ValueError(f"factor of {self.kind} must be >= 0")
        return self


class CostReference(_Model):
    """Override of the desired outputs of Eq. (42) on the analytic plant (absolute values for the
    scenario's aircraft); defaults to the final command, and is ignored on JSBSim."""

    U_fps: float | None = None
    theta_deg: float | None = None


class Scenario(_Model):
    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    aircraft: str = Field(description="aircraft data file name (aircraft_models/data) the controllers model")
    plant: Literal["analytic", "jsbsim"] = "analytic"
    jsbsim_aircraft: str = Field("c172p", description="the controllers' model when the plant is JSBSim; its "
                                 "jsbsim_model names the FDM (a model of the Cessna 182 would not fly the c172p)")
    trim: TrimSpec
    duration_s: Annotated[float, Field(gt=0, le=3600)]
    dt_s: Annotated[float, Field(gt=0, le=0.1)] = 0.01
    seed: Annotated[int, Field(ge=0, description="seed of every random signal (sensor noise, turbulence)")] = 0
    initial_offset: InitialOffset = InitialOffset()
    commands: list[CommandStep] = []
    controllers: Annotated[list[str], Field(min_length=1)]
    gains: GainsSpec = GainsSpec()
    ndi: NDISpec = NDISpec()
    adaptation: AdaptationSpec = AdaptationSpec()
    snac_ndi: SNACNDISpec = SNACNDISpec()
    failures: list[FailureSpec] = []
    cost_reference: CostReference = CostReference()
    paper_jperf: dict[str, float] = Field(default_factory=dict,
                                          description="the paper's printed Jperf per controller, for reports")
    paper_notes: dict[str, str] = Field(default_factory=dict,
                                        description="why this project's Jperf differs from the paper's, per controller")

    @field_validator("aircraft", "jsbsim_aircraft")
    @classmethod
    def _known_aircraft(cls, v: str) -> str:
        try:
            load_aircraft(v)
        except AircraftDataError as exc:
            raise ValueError(str(exc)) from None
        return v

    @field_validator("controllers")
    @classmethod
    def _known_controllers(cls, v: list[str]) -> list[str]:
        for entry in v:
            registry.parse(entry)
        if len(set(v)) != len(v):
            raise ValueError("controllers are listed more than once")
        return v

    @model_validator(mode="after")
    def _within_run(self) -> "Scenario":
        if self.dt_s > self.duration_s:
            raise ValueError("dt_s is longer than duration_s")
        for i, c in enumerate(self.commands):
            if c.time_s > self.duration_s:
                raise ValueError(f"commands.{i}.time_s {c.time_s} is after the end of the run")
        for i, f in enumerate(self.failures):
            if f.after_s > self.duration_s:
                raise ValueError(f"failures.{i}.after_s {f.after_s} is after the end of the run")
        for key in ("paper_jperf", "paper_notes"):
            unknown = set(getattr(self, key)) - set(self.controllers)
            if unknown:
                raise ValueError(f"{key} names controllers not flown: {sorted(unknown)}")
        return self


    def paper(self, controller: str, plant: str) -> tuple[float | None, str]:
        """The paper's printed Jperf and our note on it for ``controller``, or (None, "") on a plant
        they do not concern: they are for the paper's analytic aircraft only."""
        if plant != "analytic":
            return None, ""
        return self.paper_jperf.get(controller), self.paper_notes.get(controller, "")


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the field."""


def _field(loc: tuple) -> str:
    return ".".join(str(p) for p in loc) or "(top level)"


def parse_scenario(raw: object, source: str = "<scenario>") -> Scenario:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: expected a mapping of scenario fields, got {type(raw).__name__}")
    try:
        return Scenario.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        return_msg = f"{source}: {_field(err['loc'])}: {msg}"
        if len(exc.errors()) > 1:
            return_msg += f" (and {len(exc.errors()) - 1} more)"
        raise ScenarioError(return_msg) from None


def load_scenario(path: str | Path) -> Scenario:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ScenarioError(f"{path}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    return parse_scenario(raw, str(path))
