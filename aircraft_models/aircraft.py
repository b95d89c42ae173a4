"""Aircraft data: frozen, validated models loaded from ``aircraft_models/data/*.yaml``.

Every number the physics uses comes from one of these files; nothing is buried in
code. Units are in the field names (``_ft``, ``_deg``, ``_lbf``...). Aerodynamic
derivatives are per radian.
"""
from __future__ import annotations

import difflib
import functools
import hashlib
import json
import os
import re
from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .constants import G_FPS2

__all__ = ["ActuatorData", "AeroData", "AircraftData", "AircraftDataError", "CriticWeightsData", "DATA_DIR",
           "DATA_ENV", "EnvelopeData", "FlightConditionData", "GainFloorData", "GeometryData", "MAX_FILE_BYTES",
           "MassData", "NormalisationData", "NumberLoader", "PropulsionData", "available_aircraft", "load_aircraft",
           "user_data_dir"]

DATA_DIR = Path(__file__).parent / "data"


class NumberLoader(yaml.SafeLoader):
    """SafeLoader that reads ``1e4`` and ``2.443e4`` as the numbers they are (YAML 1.2). PyYAML's YAML 1.1
    makes them strings, which the lax schema used to convert; the strict schemas (a string is not a
    number) would refuse them. A quoted ``"40"`` stays a string, and is refused where a number belongs."""


#: levels of nesting an aircraft file may have (the shipped files have at most 4)
MAX_NESTING = 100


def _deeper(value: object, limit: int) -> bool:
    """Whether ``value`` (parsed YAML) nests lists or mappings more than ``limit`` levels deep."""
    level = [value]
    for _ in range(limit + 1):
        level = [v for c in level if isinstance(c, (dict, list))
                 for v in (c.values() if isinstance(c, dict) else c)]
        if not level:
            return False
    return True


class _FastNumberLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """NumberLoader on libyaml's parser where PyYAML has it: the same data in a tenth of the time (c172p's file:
    2 ms, not 24); a file it refuses is read again by NumberLoader, whose message names the problem as before."""


for _loader in (NumberLoader, _FastNumberLoader):
    _loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
        list("-+0123456789."))

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)  # strict: "2650" is not a number


class MassData(_Frozen):
    """Weight (lbf), gravity (ft/s^2) and pitch moment of inertia (slug ft^2)."""

    weight_lbf: Positive
    g_fps2: Positive = G_FPS2
    iyy_slugft2: Positive

    @property
    def mass_slug(self) -> float:
        """Mass, slug: weight over gravity."""
        return self.weight_lbf / self.g_fps2


class GeometryData(_Frozen):
    """Wing area (ft^2), mean chord (ft), and the thrust line's offset (ft) and angle (deg) of Eq. 1."""

    wing_area_ft2: Positive
    chord_ft: Positive
    thrust_offset_ft: float = 0.0
    thrust_angle_deg: float = 0.0


class AeroData(_Frozen):
    """Coefficients of Eq. 2, per radian."""

    CL0: float
    CL_alpha: Positive
    CL_alphadot: float = 0.0
    CL_q: float = 0.0
    CL_de: float
    Cm0: float
    Cm_alpha: float
    Cm_alphadot: float = 0.0
    Cm_q: float
    Cm_de: float = Field(lt=0, description="elevator power; trailing edge down is nose down")
    CD0: Positive
    CDK: Annotated[float, Field(ge=0)]
    #: beyond Eq. 2 (identified aircraft only; 0 is the paper's model): a drag term linear in alpha,
    #: CD = CD0 + CD_alpha alpha + CDK (CL0 + CL_alpha alpha)^2
    CD_alpha: float = 0.0
    #: beyond Eq. 2: prop wash on the tail, the elevator power grows with the thrust coefficient
    #: T / (qbar S): Cm_de,eff = Cm_de + Cm_de_thrust T / (qbar S) (aircraft_models/longitudinal.py)
    Cm_de_thrust: float = Field(0.0, le=0)
    #: beyond Eq. 2: the pitching moment's curvature in alpha, per rad^2 (the drag's arm about the cg:
    #: induced drag grows with alpha squared), Cm = ... + Cm_alpha2 alpha^2
    Cm_alpha2: float = 0.0


class ActuatorData(_Frozen):
    """The actuators of Eqs. 40-41: the elevator's rate limit (deg/s), second-order servo (natural
    frequency rad/s, damping) and stops (deg); the engine's first-order lag (s) and thrust range (lbf).
    """

    elevator_rate_limit_dps: Positive
    elevator_servo_wn_rad_s: Positive
    elevator_servo_zeta: Positive
    elevator_min_deg: float
    elevator_max_deg: float
    engine_time_constant_s: Positive
    #: Eq. 41 once (the paper), or twice in series with the same time constant (a piston engine and
    #: its propeller: the c172p's thrust answers a throttle step as two equal lags, docs/jsbsim.md)
    engine_lag_stages: Literal[1, 2] = 1
    thrust_min_lbf: Annotated[float, Field(ge=0)] = 0.0
    thrust_max_lbf: Positive

    @model_validator(mode="after")
    def _ordered(self) -> "ActuatorData":
        if not self.elevator_min_deg < 0 < self.elevator_max_deg:
            raise ValueError("need elevator_min_deg < 0 < elevator_max_deg")
        if not self.thrust_min_lbf < self.thrust_max_lbf:
            raise ValueError("need thrust_min_lbf < thrust_max_lbf")
        return self


class PropulsionData(_Frozen):
    """Beyond the paper's model (identified aircraft only): how the thrust of a fixed-pitch propeller
    changes with airspeed at a held throttle (the engine steady), lbf per ft/s, and its full-throttle thrust,
    tabulated over true airspeed (ft/s) and altitude (ft) (``per_fps[i_altitude][i_airspeed]``), read at
    each run's trim (:meth:`thrust_per_fps`, :meth:`max_thrust`)."""

    # tuples (hashable: a frozen model is a cache key), read from YAML's lists
    airspeeds_fps: tuple[Positive, ...] = Field(strict=False)
    altitudes_ft: tuple[float, ...] = Field(strict=False)
    per_fps: tuple[Annotated[tuple[float, ...], Field(strict=False)], ...] = Field(strict=False)
    #: full-throttle thrust at each point (lbf, same layout): the engine's ceiling there
    max_lbf: tuple[Annotated[tuple[float, ...], Field(strict=False)], ...] = Field(strict=False)

    @model_validator(mode="after")
    def _grid(self) -> "PropulsionData":
        ok = (len(self.airspeeds_fps) >= 2 and len(self.altitudes_ft) >= 1
              and all(b > a for a, b in zip(self.airspeeds_fps, self.airspeeds_fps[1:]))
              and all(b > a for a, b in zip(self.altitudes_ft, self.altitudes_ft[1:]))
              and all(len(t) == len(self.altitudes_ft) and all(len(r) == len(self.airspeeds_fps) for r in t)
                      for t in (self.per_fps, self.max_lbf))
              and all(v > 0 for r in self.max_lbf for v in r))
        if not ok:
            raise ValueError("need ascending airspeeds_fps (2 or more) and altitudes_ft, and per_fps and max_lbf a "
                             "row of len(airspeeds_fps) values per altitude (max_lbf positive)")
        return self

    def thrust_per_fps(self, airspeed_fps: float, altitude_ft: float) -> float:
        """dT/dU at a held throttle, lbf per ft/s: bilinear in the table, held at its edges."""
        return self._at(self.per_fps, airspeed_fps, altitude_ft)

    def max_thrust(self, airspeed_fps: float, altitude_ft: float) -> float:
        """Full-throttle thrust, lbf: bilinear in the table, held at its edges."""
        return self._at(self.max_lbf, airspeed_fps, altitude_ft)

    def _at(self, table, airspeed_fps: float, altitude_ft: float) -> float:
        import numpy as np

        rows = [float(np.interp(airspeed_fps, self.airspeeds_fps, r)) for r in table]
        return float(np.interp(altitude_ft, self.altitudes_ft, rows)) if len(rows) > 1 else rows[0]


class NormalisationData(_Frozen):
    """Table 2: the scales of the normalised deviations of Eqs. 3-5."""

    U_max_fps: Positive
    W_max_fps: Positive
    Q_max_dps: Positive
    theta_max_deg: Positive
    elevator_max_deg: Positive
    thrust_max_lbf: Positive


class CriticWeightsData(_Frozen):
    """The weights of Eq. 13 this aircraft's SNAC critic is trained with, where they are not the paper's
    (Sec. V: Qc = diag(2.5, 0, 0, 2.5), Rc = diag(2.5, 2.5)). They go into the critic's training settings
    (:func:`controllers.snac.critic_settings`), whose hash keys the critic, so they stay out of the data's
    content hash. Eq. 42, the cost every run is scored by, keeps the paper's weights."""

    qc: tuple[NonNegative, NonNegative, NonNegative, NonNegative] = Field(strict=False)  # a YAML list
    rc: tuple[Positive, Positive] = Field(strict=False)

    @model_validator(mode="after")
    def _some_state_weighted(self) -> "CriticWeightsData":
        if not any(self.qc):
            raise ValueError("qc weights no state: give at least one positive")
        return self


class GainFloorData(_Frozen):
    """SNAC-NDI's floor under its gains for this aircraft's model (the scenario's ``snac_ndi.min_gains``
    where a scenario leaves it unset; :func:`harness.assembly.controller_settings`)."""

    ku: NonNegative
    kq: NonNegative
    ktheta: NonNegative


class EnvelopeData(_Frozen):
    """A sane flight envelope for a plant flying this aircraft; leaving it ends a run as ``diverged``."""

    airspeed_min_fps: Positive
    airspeed_max_fps: Positive
    alpha_max_deg: Positive
    theta_max_deg: Positive
    q_max_dps: Positive


class FlightConditionData(_Frozen):
    """A flight condition: true airspeed (ft/s) and pressure altitude (ft)."""

    airspeed_fps: Positive
    altitude_ft: Annotated[float, Field(ge=-1000, le=36000)]


class AircraftData(_Frozen):
    """An aircraft data file (``aircraft_models/data/NAME.yaml``), validated: mass, geometry, the
    coefficients of Eq. 2, actuators, the normalisation of Table 2, the design condition, and the plant's
    sane envelope. Frozen; :func:`load_aircraft` reads one by name.
    """

    name: str
    description: str = ""
    source: str = ""
    mass: MassData
    geometry: GeometryData
    aero: AeroData
    actuators: ActuatorData
    normalisation: NormalisationData
    design_condition: FlightConditionData
    propulsion: PropulsionData | None = None  #: beyond the paper's model; None: thrust independent of speed
    critic_weights: CriticWeightsData | None = Field(None, exclude=True,  # in the critic's settings hash instead
                                                     description="Eq. 13's weights for this aircraft's critic "
                                                                 "(None: the paper's)")
    snac_ndi_min_gains: GainFloorData | None = Field(None, exclude=True,  # no part of the model or the critic
                                                     description="SNAC-NDI's gain floor flying this model, where "
                                                                 "a scenario sets none (None: the schema's)")
    envelope: EnvelopeData = Field(exclude=True,  # kept out of content_hash: it bounds the plant, not the model
                                   description="the analytic plant's sane envelope for this aircraft")
    jsbsim_model: str | None = Field(None, exclude=True,  # kept out of content_hash: it names the plant, not the model
                                     description="JSBSim aircraft the plant flies for this data (default c172p)")

    def content_hash(self) -> str:
        """Stable hash of every number in the file (keys sorted): trained artifacts key on it."""
        data = self.model_dump(mode="json")
        for block, key in _NEUTRAL_DEFAULTS:  # a term beyond the paper's model, absent: the model is as before
            if block in data and data[block] is not None and key in data[block] \
                    and data[block][key] == _default(block, key):
                del data[block][key]
        if data.get("propulsion") is None:
            data.pop("propulsion", None)
        blob = json.dumps(data, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def thrust_ceiling(self, airspeed_fps: float, altitude_ft: float) -> float:
        """The engine's full thrust at a condition, lbf: the propulsion table's where the data have one,
        else ``thrust_max_lbf`` (the paper's model)."""
        if self.propulsion is None:
            return self.actuators.thrust_max_lbf
        return self.propulsion.max_thrust(airspeed_fps, altitude_ft)

    def with_aero(self, **changes: float) -> "AircraftData":
        """A copy with some aerodynamic coefficients replaced (e.g. a model error)."""
        return self.model_copy(update={"aero": self.aero.model_copy(update=changes)})


#: fields beyond the paper's model that leave it unchanged at their defaults: kept out of the content hash
#: there, so an aircraft file without them keeps its hash (and its trained critic)
_NEUTRAL_DEFAULTS = (("aero", "CD_alpha"), ("aero", "Cm_de_thrust"), ("aero", "Cm_alpha2"),
                     ("actuators", "engine_lag_stages"))


def _default(block: str, key: str):
    return AircraftData.model_fields[block].annotation.model_fields[key].default


class AircraftDataError(ValueError):
    """An aircraft name or data file that cannot be used."""


#: environment variable naming the user's aircraft directory (where ``harness fit-model`` writes)
DATA_ENV = "HARNESS_DATA_DIR"


def user_data_dir() -> Path:
    """The user's aircraft: ``$HARNESS_DATA_DIR``, else the XDG data directory
    (``~/.local/share/snac-ndi-harness/aircraft``); never the package's shipped data."""
    root = os.environ.get(DATA_ENV)
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(xdg) / "snac-ndi-harness" / "aircraft"


def available_aircraft() -> list[str]:
    """Shipped aircraft, then the user's (data/jsbsim/ holds the JSBSim adapter's files, not aircraft)."""
    shipped = {p.stem for p in DATA_DIR.glob("*.yaml")}
    return sorted(shipped) + sorted({p.stem for p in user_data_dir().glob("*.yaml")} - shipped)


def load_aircraft(name_or_path: str | Path) -> AircraftData:
    """Load an aircraft by name (a file in ``aircraft_models/data``, else in :func:`user_data_dir`) or
    by path. A shipped name is never shadowed by a user's file of the same name.

    Parameters
    ----------
    name_or_path : str or Path
        ``cessna182``, or a ``.yaml`` file.

    Returns
    -------
    AircraftData
        The validated data (frozen).

    Raises
    ------
    AircraftDataError
        No such aircraft, or a file the schema refuses.
    """
    path = Path(name_or_path)
    try:
        if path.suffix not in (".yaml", ".yml"):
            path = DATA_DIR / f"{name_or_path}.yaml"
            if not path.exists():
                path = user_data_dir() / f"{name_or_path}.yaml"
            if not path.exists():
                raise AircraftDataError(
                    f"unknown aircraft {str(name_or_path)!r}; available: {', '.join(available_aircraft())}"
                )
        st = path.stat()
        resolved = str(path.resolve())
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name; OSError: a name too long, a loop
        if isinstance(exc, AircraftDataError):
            raise
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise AircraftDataError(f"{str(path)[:200]}: cannot read aircraft data: {why}") from None
    return _read_aircraft(resolved, st.st_mtime_ns, st.st_size)


#: an aircraft data file is a page of numbers; a larger file is not one (and is not read whole)
MAX_FILE_BYTES = 256 * 1024


@functools.lru_cache(maxsize=64)
def _read_aircraft(path_str: str, mtime_ns: int, size: int) -> AircraftData:
    """One parse per file version (keyed by its modification time and size): the data are frozen, so
    every caller may share them; a parse is about 10 ms, a whole compiled flight 13-23 ms.

    A file that is not UTF-8 YAML of a mapping (a binary file, a damaged one) is an
    :class:`AircraftDataError` naming it, never a decoding traceback."""
    path = Path(path_str)
    try:
        with open(path, "rb") as f:
            blob = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise AircraftDataError(f"{path}: cannot read aircraft data: {exc.strerror or exc}") from None
    if len(blob) > MAX_FILE_BYTES:
        raise AircraftDataError(f"{path}: above {MAX_FILE_BYTES} bytes, not an aircraft data file")
    if b"\0" in blob:
        raise AircraftDataError(f"{path}: a binary file, not aircraft data (YAML)")
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise AircraftDataError(f"{path}: not UTF-8 text (byte {exc.start}), not aircraft data (YAML)") from None
    try:
        try:
            raw = yaml.load(text, Loader=_FastNumberLoader)  # noqa: S506 (a SafeLoader's equal)
        except yaml.YAMLError:
            raw = yaml.load(text, Loader=NumberLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise AircraftDataError(f"{path}: not valid YAML{where}: {getattr(exc, 'problem', None) or exc}") from None
    except RecursionError:
        raise AircraftDataError(f"{path}: nested too deeply for aircraft data") from None
    if _deeper(raw, MAX_NESTING):  # libyaml parses what PyYAML's recursion refused (about 490 levels)
        raise AircraftDataError(f"{path}: nested too deeply for aircraft data")
    if not isinstance(raw, dict):
        raise AircraftDataError(f"{path}: expected a mapping of aircraft data fields, got {type(raw).__name__}")
    try:
        return AircraftData.model_validate(raw)
    except ValidationError as exc:
        errors = exc.errors()
        # an unknown key first, with the missing key it is close to: a misspelt key is also a missing one
        err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            missing = [str(e["loc"][-1]) for e in errors if e["type"] == "missing" and e["loc"][:-1] == err["loc"][:-1]]
            close = difflib.get_close_matches(str(err["loc"][-1]), missing, n=1)
            msg = "unknown key" + (f" (did you mean {close[0]}?)" if close else "")
        raise AircraftDataError(f"{path}: {field}: {msg}") from None
    except RecursionError:
        raise AircraftDataError(f"{path}: nested too deeply for aircraft data") from None
