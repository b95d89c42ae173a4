"""The per-aircraft numbers of the JSBSim adapter and of model identification, read from
``aircraft_models/data/jsbsim/<model>.yaml`` into frozen models (nothing defaulted in code).

They sit apart from the analytic aircraft data (``aircraft_models/data/<name>.yaml``): those files
are what a SNAC critic is trained on and keyed by, and what ``harness fit-model`` writes; these
describe how the adapter flies and identifies one JSBSim model. A second JSBSim aircraft is one
such file (and its fitted analytic data).
"""
from __future__ import annotations

from functools import cache
from typing import Annotated

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..aircraft import DATA_DIR, EnvelopeData
from ..plant import PlantError

__all__ = ["FitSettings", "JSBSIM_DATA_DIR", "JSBSimData", "JSBSimSettings", "available_jsbsim_models",
           "load_jsbsim_data"]

JSBSIM_DATA_DIR = DATA_DIR / "jsbsim"

Positive = Annotated[float, Field(gt=0)]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class JSBSimSettings(_Frozen):
    """The adapter's numbers (units in the names)."""

    fdm_rate_hz: Positive = Field(description="JSBSim's nominal rate: the FDM step is dt / ceil(dt * rate) "
                                              "unless the scenario sets jsbsim.fdm_rate_hz")
    # thrust map grid: throttle 0..1 by this step, forward airspeed over this range by this step
    map_throttle_step: Positive
    map_airspeed_min_fps: Positive
    map_airspeed_max_fps: Positive
    map_airspeed_step_fps: Positive
    map_thrust_step_lbf: Positive = Field(description="grid of the inverted map")
    map_march_dt_s: Positive = Field(description="engine marching step after JSBSim's steady-state guess")
    map_march_tol_lbf: Positive = Field(description="steady when the thrust changes less than this per step...")
    map_march_calm_steps: Annotated[int, Field(ge=1)] = Field(description="...for this many steps in a row")
    map_march_max_steps: Annotated[int, Field(ge=1)]
    # lateral hold, per unit of aileron / rudder command (norm) per rad or rad/s
    k_phi: float
    k_phi_integral: float = Field(description="per rad s: removes the bank a changed propeller torque leaves")
    k_p: float
    k_beta: float
    k_r: float
    reset_match_tol: Positive = Field(description="initial state within this of the trim: no re-initialisation")


class FitSettings(_Frozen):
    """Model identification's sample grids (offsets from the trim) and the actuator numbers it cannot measure."""

    alpha_offsets_deg: tuple[float, ...]
    q_offsets_dps: tuple[float, ...]
    elevator_offsets_deg: tuple[float, ...]
    grid_airspeeds_fps: tuple[float, ...] = Field(description="the trims identified: true airspeeds...")
    grid_altitudes_ft: tuple[float, ...] = Field(description="...times altitudes")
    alphadot_probe_elevator_deg: float = Field(description="an elevator offset whose accelerations give alpha-dot")
    engine_step_lbf: Positive = Field(description="thrust step for the engine time constant")
    alpha_max_fit_deg: Positive = Field(5.0, description="samples above this angle of attack are left out of the "
                                        "static fit: the linear lift curve of Eq. 2 ends there (c172p: the "
                                        "lift table's slope jumps at 5.2 deg)")
    speed_step_fps: Positive = Field(5.0, description="airspeed step for the steady thrust's dT/dU")
    engine_step_s: Positive
    fdm_dt_s: Positive
    rate_limit_dps: Positive = Field(description="written as the elevator rate limit (the FCS has none: wide)")
    servo_wn_rad_s: Positive = Field(description="written as the servo bandwidth (fast enough to be invisible)")
    servo_zeta: Positive


class JSBSimData(_Frozen):
    """One JSBSim aircraft's data file."""

    model: str
    adapter: JSBSimSettings
    identification: FitSettings
    envelope: EnvelopeData


def available_jsbsim_models() -> list[str]:
    """The JSBSim aircraft with adapter numbers (``aircraft_models/data/jsbsim/*.yaml``), sorted."""
    return sorted(p.stem for p in JSBSIM_DATA_DIR.glob("*.yaml"))


@cache
def load_jsbsim_data(model: str) -> JSBSimData:
    """The data file of JSBSim aircraft ``model``; raises :class:`PlantError` naming the file and field."""
    path = JSBSIM_DATA_DIR / f"{model}.yaml"
    if not path.is_file():
        raise PlantError(f"unknown JSBSim aircraft {model!r}; supported: {', '.join(available_jsbsim_models())}")
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
        data = JSBSimData.model_validate(raw)
    except (OSError, yaml.YAMLError) as exc:
        raise PlantError(f"{path}: cannot read JSBSim aircraft data: {exc}") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        raise PlantError(f"{path}: {'.'.join(map(str, err['loc'])) or '(top level)'}: {err['msg']}") from None
    if data.model != model:
        raise PlantError(f"{path}: model: {data.model!r} in a file named after {model!r}")
    return data
