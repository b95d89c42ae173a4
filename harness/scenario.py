"""Scenario files: a frozen pydantic schema for the YAML a user writes.

Unknown keys, missing keys, wrong types, non-physical or non-finite numbers (NaN,
infinity), unknown controllers, aircraft or failure kinds, controller combinations
that cannot be built, and runs of more than :data:`MAX_STEPS` steps are all refused
with a :class:`ScenarioError` that names the file and the field. The file itself
must be UTF-8 text of at most :data:`MAX_FILE_BYTES`, YAML without duplicate keys or
aliases, nested at most :data:`MAX_DEPTH` deep.
"""
from __future__ import annotations

import difflib
import os
from pathlib import Path
from typing import Annotated, Literal, TypeVar, get_args

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

from aircraft_models.aircraft import AircraftDataError, NumberLoader, load_aircraft
from aircraft_models.failures import FAILURE_KINDS, FailureSpec
from aircraft_models.wind import AtmosphereSpec
from controllers import registry
from harness.loop.sensors import SensorSpec
from harness.plants import DEFAULT_PLANT, PlantName
from harness.plants import entry as plant_entry

__all__ = ["AdaptationSpec", "AnalysisSpec", "BYTES_PER_STEP", "KNOWN_AIRCRAFT",
           "CommandStep", "CostReference", "CriterionSpec",
           "FidelityTolerance", "GainChangeSpec", "GainsSpec", "InitialOffset", "JSBSimSpec", "MAX_DEPTH",
           "MAX_FILE_BYTES", "MAX_STEPS",
           "MinGainsSpec", "NDISpec", "SNACNDISpec", "Scenario", "ScenarioError", "StrictLoader", "TrimSpec",
           "final_window_warning", "first_error", "load_scenario", "parse_scenario", "read_yaml", "resolve_scenario",
           "shipped_scenarios_dir", "validate_fields"]

#: the validation context's key of aircraft names known to load (a campaign's samples: its first sample read them),
#: so that a sample's validation does not read the aircraft's file again
KNOWN_AIRCRAFT = "known_aircraft"
#: a scenario is a page of YAML; anything larger is a mistake (and would be copied into every summary.json)
MAX_FILE_BYTES = 256 * 1024
#: nesting deeper than this is not a scenario (the schema itself is four levels deep)
MAX_DEPTH = 12
#: steps per controller (duration_s / dt_s): 1e6 is 10000 s at 0.01 s, or 1000 s at 1 ms
MAX_STEPS = 1_000_000
#: memory the results of one step take, all channels and telemetry (for the estimate in the message)
BYTES_PER_STEP = 400


class _Model(BaseModel):
    # allow_inf_nan=False: NaN or infinity is refused for every float, so no run starts from one; strict: a
    # string is not a number ("40" for duration_s is refused, not flown), nor a bool; an int is still a float
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, strict=True)


class TrimSpec(_Model):
    """The trim condition every run starts from: true airspeed (ft/s) and pressure altitude (ft)."""

    airspeed_fps: Annotated[float, Field(gt=0, description="true airspeed, ft/s")]
    altitude_ft: Annotated[float, Field(ge=-1000, le=36000, description="pressure altitude, ft")]


class InitialOffset(_Model):
    """Deviation of the initial state from trim, physical units."""

    U_fps: float = 0.0
    W_fps: float = 0.0
    Q_dps: float = 0.0
    theta_deg: float = 0.0


class CommandStep(_Model):
    """A step of the reference on one channel at ``time_s``: ``size`` in ft/s for U, deg for theta."""

    channel: Literal["U", "theta"] = Field(description="forward velocity (ft/s) or pitch angle (deg)")
    time_s: Annotated[float, Field(ge=0)]
    size: float = Field(description="step size: ft/s for U, deg for theta")


class GainsSpec(_Model):
    """NDI gains (Eqs. 20, 23); SNAC-NDI's initial gains."""

    ku: Annotated[float, Field(gt=0)] = 0.2
    kq: Annotated[float, Field(gt=0)] = 1.0
    ktheta: Annotated[float, Field(gt=0)] = 2.0


class NDISpec(_Model):
    """NDI's options: the exact inverse of Eq. 6 (Eqs. 22, 25) or the approximate one (Eqs. 33-34), and
    which pitch-rate feedback ``kq`` multiplies (Eq. 23 or Eq. 34).
    """

    inverse: Literal["exact", "approximate"] = Field(
        "exact", description="exact inversion of Eq. 6 (Eqs. 22, 25) or the approximate Eq. 33")
    pitch_rate_feedback: Literal["eq23", "eq34"] = Field(
        "eq34", description="kq multiplies x3 = Q/Q_max (Eq. 34) or dy2/dt = Q/theta_max (Eq. 23)")


class AdaptationSpec(_Model):
    """Adaptive bias correctors of Eqs. 38-39, used by controllers listed with '+abc' (modelling error
    from the commands through the modelled actuators), '+abc_achieved' (from the achieved controls) or
    '+abc_desired' (the paper's desired-minus-measured acceleration)."""

    learning_rate_velocity: Annotated[float, Field(ge=0, description="eta of the velocity loop, per sample")] = 0.01
    learning_rate_pitch: Annotated[float, Field(ge=0, description="eta of the pitch loop, per sample")] = 0.13
    sigma: Annotated[float, Field(ge=0, description="sigma-modification, per sample")] = 1e-4
    max_weight_velocity: Annotated[float, Field(gt=0, description="bound on the velocity weight of '+abc' and "
                                                                  "'+abc_achieved', ft/s^2")] = 20.0
    # 600, not 200: on JSBSim an elevator at 0.2-0.4 of its effectiveness needs a pitch correction beyond
    # 200 deg/s^2 (the weight sat on that clip in 12 of 40 samples of campaigns/elevator_scale.yaml); the
    # analytic plant's largest over every campaign is 122 (docs/campaigns.md)
    max_weight_pitch: Annotated[float, Field(gt=0, description="bound on the pitch weight of '+abc' and "
                                                               "'+abc_achieved', deg/s^2")] = 600.0


class MinGainsSpec(_Model):
    """SNAC-NDI's floor under its gains (half the paper's NDI gains 0.2/1/2 by default)."""

    ku: Annotated[float, Field(ge=0)] = 0.1
    kq: Annotated[float, Field(ge=0)] = 0.5
    ktheta: Annotated[float, Field(ge=0)] = 1.0


class GainChangeSpec(_Model):
    """SNAC-NDI's bounded-variation rule (Sec. III.C step 4): ``clip`` moves each gain at most
    ``max_per_step`` towards its Eqs. 29/32 value; ``reject`` keeps the previous gains of a loop
    when any would move further."""

    rule: Literal["reject", "clip"] = "clip"
    max_per_step: Annotated[float, Field(gt=0, description="largest gain change per control step")] = 0.5


class SNACNDISpec(_Model):
    """Online gain selection of SNAC-NDI, Eqs. 28-32."""

    r1: Annotated[float, Field(gt=0, description="weight on matching the SNAC output dynamics")] = 10.0
    r2: Annotated[float, Field(gt=0, description="weight on the change of the gains")] = 1.0
    gain_change: GainChangeSpec = GainChangeSpec()
    min_gains: MinGainsSpec = Field(MinGainsSpec(), description=(
        "Hurwitz test with a margin: no gain is moved below these (zeros: the paper's k > 0). Unset, the "
        "controllers' aircraft data may give their own (snac_ndi_min_gains: c172p), else these defaults"))

    @model_validator(mode="before")
    @classmethod
    def _old_max_gain_change(cls, raw: object) -> object:
        """Files written before the rule was a setting: ``max_gain_change: x`` meant reject at x."""
        if isinstance(raw, dict) and "max_gain_change" in raw:
            raw = dict(raw)
            if "gain_change" in raw:
                raise ValueError("give gain_change or the older max_gain_change, not both")
            raw["gain_change"] = {"rule": "reject", "max_per_step": raw.pop("max_gain_change")}
        return raw


class JSBSimSpec(_Model):
    """How the JSBSim plant steps. The controller runs every ``dt_s`` (control rate 1/dt_s) and its
    commands are held (zero-order hold) over the FDM steps between; the FDM steps at its own rate."""

    fdm_rate_hz: Annotated[float, Field(gt=0, le=10000, description=(
        "FDM rate, Hz: a whole multiple of the control rate 1/dt_s (e.g. 200 with dt_s 0.01). Unset: the "
        "JSBSim aircraft's nominal rate rounded up to a whole multiple (aircraft_models/data/jsbsim, 120 Hz: "
        "200 Hz at dt_s 0.01)"))] | None = None


class AnalysisSpec(_Model):
    """Frequency-domain analysis of every run (:mod:`harness.analysis`): the stability margins of the
    closed loop linearised with the adaptation frozen, broken at the elevator and the throttle."""

    margins: bool = Field(True, description="compute the margins (metrics margin_*, summary.json margins); a "
                          "run that did not end ok, or a controller without a linearisable form, gets none")
    at_s: Annotated[float, Field(ge=0, description=(
        "linearise about the run's state, gains and bias weights at this time, s; unset: about the plant's "
        "trim with the controller as it starts (the scenario's gains, zero weights)"))] | None = None
    handling_qualities: bool = Field(False, description="also the handling qualities of the linearised pitch-"
                                     "attitude response (summary.json handling_qualities, metrics handling_*; "
                                     "a lower-order equivalent-system fit, about 1 s a controller)")


class CostReference(_Model):
    """Override of the desired outputs of Eq. 42 on the analytic plant (absolute values for the
    scenario's aircraft); defaults to the final command, and is ignored on JSBSim."""

    U_fps: float | None = None
    theta_deg: float | None = None


class CriterionSpec(_Model):
    """A limit on one metric of harness/judge/metrics.py; neither bound waives the criterion."""

    min: float | None = None
    max: float | None = None
    reason: str = Field("", description="why this scenario sets or loosens the limit; shown in reports")

    @model_validator(mode="after")
    def _ordered(self) -> "CriterionSpec":
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"min {self.min} is above max {self.max}")
        return self


class FidelityTolerance(_Model):
    """Accepted difference between the plants on one channel, in its units (``rms`` defaults to ``max``)."""

    max: Annotated[float, Field(ge=0)]
    rms: Annotated[float, Field(ge=0)] | None = None


class Scenario(_Model):
    """One scenario file, validated: the aircraft and plant, the trim, the run's length and step, the
    commands, the controllers flown side by side and their options, failures, sensors and atmosphere, the
    acceptance criteria, and the paper's numbers for reports.

    Frozen; every field is described in the schema (``Scenario.model_json_schema()``) and shown in the
    README's example. A changed copy that is validated again: :func:`harness.api.scenario_with`.
    """

    name: Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$",
                               description="names the results directory: letters, digits, '_', '.', '-', not "
                                           "starting with '.' or '-' (so never '.', '..' or a hidden file)")]
    description: str = ""
    aircraft: str = Field(description="aircraft data file name (aircraft_models/data) the controllers model")
    plant: PlantName = DEFAULT_PLANT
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
    jsbsim: JSBSimSpec = Field(default_factory=JSBSimSpec, description="how the JSBSim plant steps (plant: jsbsim)")
    analysis: AnalysisSpec = Field(default_factory=AnalysisSpec,
                                   description="stability margins of each run (harness.analysis)")
    failures: list[FailureSpec] = Field(default_factory=list,
                                        description="failures, by kind (aircraft_models.failures)")
    sensors: list[SensorSpec] = Field(default_factory=list,
                                     description="sensor errors per signal (harness.loop.sensors)")
    atmosphere: AtmosphereSpec = Field(default_factory=AtmosphereSpec,
                                       description="wind, gusts, turbulence (aircraft_models.wind)")
    cost_reference: CostReference = CostReference()
    criteria: dict[str, CriterionSpec] = Field(
        default_factory=dict, description="acceptance criteria by metric name, {min, max, reason}: set, tighten, "
        "loosen or waive the defaults of harness/judge/verdicts.py")
    fidelity_tolerance: dict[str, FidelityTolerance] = Field(
        default_factory=dict, description="harness fidelity: per channel (U_fps, thrust_lbf, ku, ...) the largest "
        "and RMS analytic-JSBSim difference accepted, over the defaults of harness/studies/fidelity.py")
    paper_jperf: dict[str, float] = Field(default_factory=dict,
                                          description="the paper's printed Jperf per controller, for reports")
    paper_notes: dict[str, str] = Field(default_factory=dict,
                                        description="why this project's Jperf differs from the paper's, per controller")

    @field_validator("aircraft", "jsbsim_aircraft")
    @classmethod
    def _known_aircraft(cls, v: str, info: ValidationInfo) -> str:
        if v in (info.context or {}).get(KNOWN_AIRCRAFT, ()):  # read already by this process's caller (a campaign)
            return v
        try:
            load_aircraft(v)
        except AircraftDataError as exc:
            raise ValueError(str(exc)) from None
        return v

    @field_validator("criteria")
    @classmethod
    def _known_metrics(cls, v: dict[str, CriterionSpec]) -> dict[str, CriterionSpec]:
        from harness.judge.metrics import known_metric

        unknown = sorted(k for k in v if not known_metric(k))
        if unknown:
            raise ValueError(f"unknown metric {unknown[0]!r} (metric names: harness/judge/metrics.py)")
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
        rate = self.jsbsim.fdm_rate_hz
        if rate is not None and abs(rate * self.dt_s - round(rate * self.dt_s)) > 1e-6 * rate * self.dt_s \
                or rate is not None and round(rate * self.dt_s) < 1:
            raise ValueError(f"jsbsim.fdm_rate_hz {rate:g} is not a whole multiple of the control rate "
                             f"1/dt_s = {1 / self.dt_s:g} Hz")
        steps = self.duration_s / self.dt_s
        if steps > MAX_STEPS:
            total = steps * len(self.controllers)
            raise ValueError(f"duration_s / dt_s is {steps:.3g} steps per controller ({total:.3g} for "
                             f"{len(self.controllers)} controllers, about {total * BYTES_PER_STEP / 2**30:.3g} GiB of "
                             f"results), above the limit of {MAX_STEPS:.0e}; use a larger dt_s or a shorter run")
        for i, c in enumerate(self.commands):
            if c.time_s > self.duration_s:
                raise ValueError(f"commands.{i}.time_s {c.time_s} is after the end of the run")
        for i, f in enumerate(self.failures):
            if f.after_s > self.duration_s:
                raise ValueError(f"failures.{i}.after_s {f.after_s} is after the end of the run")
        for i, se in enumerate(self.sensors):
            if se.after_s > self.duration_s:
                raise ValueError(f"sensors.{i}.after_s {se.after_s} is after the end of the run")
        for i, g in enumerate(self.atmosphere.gusts):
            if g.time_s > self.duration_s:
                raise ValueError(f"atmosphere.gusts.{i}.time_s {g.time_s} is after the end of the run")
        turb = self.atmosphere.turbulence
        if turb is not None and turb.after_s > self.duration_s:
            raise ValueError(f"atmosphere.turbulence.after_s {turb.after_s} is after the end of the run")
        for key in ("paper_jperf", "paper_notes"):
            unknown = set(getattr(self, key)) - set(self.controllers)
            if unknown:
                raise ValueError(f"{key} names controllers not flown: {sorted(unknown)}")
        return self


    def paper(self, controller: str, plant: str) -> tuple[float | None, str]:
        """The paper's printed Jperf and our note on it for ``controller``, or (None, "") on a plant
        they do not concern: they are for the paper's analytic aircraft only."""
        if not plant_entry(plant).paper:
            return None, ""
        return self.paper_jperf.get(controller), self.paper_notes.get(controller, "")


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the field."""


def _field(loc: tuple) -> str:
    # a tagged union puts the tag (the failure kind) in the location: leave it out
    return ".".join(str(p) for p in loc if p not in FAILURE_KINDS) or "(top level)"


def _models_in(tp: object) -> list[type[BaseModel]]:
    """The schema classes an annotation holds (``list[X]``, ``dict[str, X]``, ``X | None``, a union)."""
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [tp]
    return [m for a in get_args(tp) for m in _models_in(a)]


def _known_keys(model: type[BaseModel] | None, loc: tuple) -> list[str]:
    """The keys the schema ``model`` accepts at ``loc`` (a mapping's location), for suggestions."""
    if model is None:
        return []
    models = [model]
    for part in loc:
        if isinstance(part, int):
            continue
        fields = [m.model_fields[part] for m in models if part in m.model_fields]
        if fields:
            models = [c for f in fields for c in _models_in(f.annotation)]
        # else a mapping's key (a criterion name) or a union's tag (a failure kind): the same classes go on
        if not models:
            return []
    return sorted({k for m in models for k in m.model_fields})


def first_error(exc: ValidationError, model: type[BaseModel] | None = None) -> str:
    """``field: what is wrong`` of a validation error's first problem, ``(and N more)`` after it: the one
    line every schema of the harness (scenarios, campaigns, suites) gives.

    An unknown key comes first, with the close match among the keys ``model`` accepts there: a misspelt
    required key is also a missing one, and "duration_s: Field required" alone would hide the typo."""
    errors = exc.errors()
    unknown = [e for e in errors if e["type"] == "extra_forbidden"]
    err = unknown[0] if unknown else errors[0]
    msg = err["msg"].removeprefix("Value error, ")
    loc = tuple(err["loc"])
    if err["type"] == "extra_forbidden":
        missing = [str(e["loc"][-1]) for e in errors if e["type"] == "missing" and tuple(e["loc"][:-1]) == loc[:-1]]
        close = difflib.get_close_matches(str(loc[-1]), missing, n=1) or \
            difflib.get_close_matches(str(loc[-1]), _known_keys(model, loc[:-1]), n=1)
        msg = "unknown key" + (f" (did you mean {close[0]}?)" if close else "")
    if err["type"] in ("union_tag_invalid", "union_tag_not_found"):
        loc += ("kind",)
        msg = f"unknown failure kind; known: {', '.join(FAILURE_KINDS)}" if err["type"] == "union_tag_invalid" \
            else "missing; known kinds: " + ", ".join(FAILURE_KINDS)
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{_field(loc)}: {msg}{more}"


M = TypeVar("M", bound=BaseModel)


def validate_fields(model: type[M], raw: object, source: str, error: type[Exception], what: str,
                    context: dict | None = None) -> M:
    """``raw`` (a file's YAML data) validated as ``model`` (with the validators' ``context``): anything but a
    mapping, or the schema's first problem (:func:`first_error`), raises ``error`` with one line naming ``source``."""
    if not isinstance(raw, dict):
        raise error(f"{source}: expected a mapping of {what} fields, got {type(raw).__name__}")
    try:
        return model.model_validate(raw, context=context)
    except ValidationError as exc:
        raise error(f"{source}: {first_error(exc, model)}") from None


def parse_scenario(raw: object, source: str = "<scenario>", context: dict | None = None) -> Scenario:
    """A scenario from the mapping of a YAML file (or one built in code), validated by the schema.

    Parameters
    ----------
    raw : object
        The scenario's fields, as plain data (a mapping; anything else is refused).
    source : str
        Where it came from, the start of every error message (a file name).
    context : dict, optional
        The validators' context: :data:`KNOWN_AIRCRAFT`, names whose data need not be read again.

    Returns
    -------
    Scenario
        The validated, frozen scenario.

    Raises
    ------
    ScenarioError
        Not a mapping, or the schema's first problem, in one line naming ``source`` and the field.
    """
    return validate_fields(Scenario, raw, source, ScenarioError, "scenario", context)


class StrictLoader(NumberLoader):
    """SafeLoader that refuses duplicate keys (the last would silently win) and aliases (``*name``:
    a few bytes can expand to an exponential tree), and reads ``2.443e4`` as a number (:class:`NumberLoader`)."""

    def compose_node(self, parent, index):
        """Refuse an alias (``*name``), else compose the node as SafeLoader does."""
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.constructor.ConstructorError(None, None, "YAML aliases (*name) are not accepted in a "
                                                    "scenario", event.start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        """Refuse a duplicate or unhashable key, naming its line, else build the mapping as SafeLoader does."""
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise yaml.constructor.ConstructorError(None, None, "a mapping key must be a plain value",
                                                        key_node.start_mark) from None
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (first at line {seen[key] + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


def _depth(obj: object, limit: int) -> int:
    """Nesting depth of ``obj``, stopping once above ``limit``."""
    if limit < 0 or not isinstance(obj, (dict, list)):
        return 0
    children = obj.values() if isinstance(obj, dict) else obj
    return 1 + max((_depth(c, limit - 1) for c in children), default=0)


def shipped_scenarios_dir() -> Path:
    """The paper's cases: installed with the package (``harness_scenarios``), else the checkout's scenarios/."""
    try:
        import harness_scenarios  # installed from scenarios/ (pyproject.toml: package-dir)

        paths = list(getattr(harness_scenarios, "__path__", []))
        if paths:
            return Path(paths[0])
    except ImportError:
        pass
    return Path(__file__).resolve().parent.parent / "scenarios"


def resolve_scenario(path: str | Path) -> Path:
    """``path`` if it exists; else a shipped scenario of that name (``engine_fail``, ``engine_fail.yaml``
    or ``scenarios/engine_fail.yaml``), so that the paper's cases run from any directory."""
    p = Path(path)
    try:
        if p.exists() or p.is_absolute() or len(p.parts) > 2 or (len(p.parts) == 2 and p.parts[0] != "scenarios"):
            return p
    except (OSError, ValueError):  # a name too long, a NUL in it: read_yaml says so in one line
        return p
    shipped = shipped_scenarios_dir() / (p.name if p.suffix in (".yaml", ".yml") else f"{p.name}.yaml")
    return shipped if shipped.is_file() else p


def read_yaml(path: Path, error: type[Exception] = ScenarioError, what: str = "scenario") -> tuple[str, object]:
    """The text and the data of a YAML file the user wrote (a scenario, a campaign, a suite), read strictly:
    UTF-8 text of at most :data:`MAX_FILE_BYTES`, no duplicate keys or aliases, nesting at most
    :data:`MAX_DEPTH` levels; anything else raises ``error`` with one line naming the file."""
    try:
        size = os.stat(path).st_size
        if size > MAX_FILE_BYTES:
            raise error(f"{path}: {size} bytes, above the limit of {MAX_FILE_BYTES} bytes for a {what} "
                        f"file (a {what} is a page of YAML)")
        with open(path, "rb") as f:
            blob = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise error(f"{str(path)[:200]}: cannot read: {exc.strerror or exc}") from None
    except ValueError as exc:  # a NUL byte in the path
        raise error(f"{str(path)[:200]!r}: cannot read: {exc}") from None
    if len(blob) > MAX_FILE_BYTES:
        raise error(f"{path}: above the limit of {MAX_FILE_BYTES} bytes for a {what} file")
    if b"\0" in blob:
        raise error(f"{path}: a binary file, not a YAML {what}")
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = blob[:exc.start].count(b"\n") + 1
        raise error(f"{path}: not UTF-8 text (byte {exc.start}, line {line})") from None
    try:
        raw = yaml.load(text, Loader=StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except RecursionError:
        raise error(f"{path}: nested too deeply (at most {MAX_DEPTH} levels)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise error(f"{path}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if _depth(raw, MAX_DEPTH) > MAX_DEPTH:
        raise error(f"{path}: nested too deeply (at most {MAX_DEPTH} levels)")
    return text, raw


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file, or a shipped scenario by name.

    Parameters
    ----------
    path : str or Path
        A scenario file, or the name of a shipped one (``engine_fail``, ``engine_fail.yaml``,
        ``scenarios/engine_fail.yaml``) when no such file exists (:func:`resolve_scenario`).

    Returns
    -------
    Scenario
        The validated, frozen scenario.

    Raises
    ------
    ScenarioError
        The file cannot be read, is not strict YAML (:func:`read_yaml`) or is refused by the schema;
        one line naming the file and the field.
    """
    path = resolve_scenario(path)
    _, raw = read_yaml(path)
    return parse_scenario(raw, str(path))


def final_window_warning(sc: Scenario) -> str | None:
    """Why a scenario's runs will be ``undetermined`` before they fly, or None: its last event (command,
    failure, end of a discrete gust; the start of the run when it has none) leaves no final window
    (:func:`harness.judge.metrics.final_window`), so the final-window criteria cannot be judged.

    Parameters
    ----------
    sc : Scenario
        The scenario as loaded.

    Returns
    -------
    str or None
        One sentence naming the last event and the ``duration_s`` that gives a final window (the last
        event + :data:`~harness.judge.metrics.SETTLE_S` + :data:`~harness.judge.metrics.MIN_WINDOW_S`);
        None when the runs have one.
    """
    from harness.judge.metrics import MIN_WINDOW_S, SETTLE_S, WINDOW_S, final_window

    events: list[tuple[float, str]] = [(c.time_s, f"the {c.channel} command at {c.time_s:g} s") for c in sc.commands]
    events += [(f.after_s, f"the {f.kind} failure at {f.after_s:g} s") for f in sc.failures]
    if sc.atmosphere is not None:
        events += [(g.time_s + g.length_s, f"the end of the gust at {g.time_s:g} s ({g.time_s + g.length_s:g} s)")
                   for g in sc.atmosphere.gusts]
    if final_window(sc.duration_s, 0.0, [t for t, _ in events], WINDOW_S, SETTLE_S, MIN_WINDOW_S) is not None:
        return None
    last, what = max(events, key=lambda e: e[0], default=(0.0, "the start of the run (no command, failure or gust)"))
    need = last + SETTLE_S + MIN_WINDOW_S
    return (f"no final window: {what} leaves {sc.duration_s - last:g} s of the {sc.duration_s:g} s run, less than "
            f"the {SETTLE_S:g} s to settle plus a {MIN_WINDOW_S:g} s window, so the final-window criteria cannot be "
            f"judged (a run that fails no other criterion is undetermined); duration_s {need:g} gives a final window")
