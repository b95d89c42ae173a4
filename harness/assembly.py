"""The controllers of a scenario as every stage builds them: the controllers' model (Eq. 7 about the model's
own trim) and the one path from a scenario's controller options to the factories. :mod:`harness.run` flies
with them and :mod:`harness.analysis` linearises with them (both import them from here, so neither imports
the other)."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

from aircraft_models.affine import AffineModel, controllers_model
from aircraft_models.aircraft import AircraftData
from aircraft_models.normalisation import Normalisation
from aircraft_models.trim import trim_level_flight
from controllers import registry
from controllers.base import Gains

if TYPE_CHECKING:
    from harness.scenario import Scenario

__all__ = ["controller_model", "controller_settings", "snac_ndi_floor"]


def controller_model(aircraft: AircraftData, airspeed_fps: float, altitude_ft: float) -> AffineModel:
    """The controllers' model: Eq. 7 about the model's own trim at the scenario's condition."""
    trim = trim_level_flight(aircraft, airspeed_fps, altitude_ft)
    return controllers_model(aircraft, Normalisation.from_data(trim, aircraft.normalisation))


def snac_ndi_floor(sc: Scenario, aircraft: AircraftData) -> Any:
    """SNAC-NDI's gain floor (ku, kq, ktheta fields): the one a scenario sets, else the aircraft's own (its
    data's ``snac_ndi_min_gains``), else the schema's default."""
    s = sc.snac_ndi
    if "min_gains" not in s.model_fields_set and aircraft.snac_ndi_min_gains:
        return aircraft.snac_ndi_min_gains
    return s.min_gains


def controller_settings(sc: Scenario, aircraft: AircraftData) -> registry.ControllerSettings:
    """The one path from a scenario's controller options (and their schema defaults) to the factories."""
    a, s = sc.adaptation, sc.snac_ndi
    f = snac_ndi_floor(sc, aircraft)
    return registry.ControllerSettings(
        aircraft=aircraft, gains=Gains(sc.gains.ku, sc.gains.kq, sc.gains.ktheta), inverse=sc.ndi.inverse,
        pitch_rate_feedback=sc.ndi.pitch_rate_feedback, learning_rate_velocity=a.learning_rate_velocity,
        learning_rate_pitch=a.learning_rate_pitch, sigma=a.sigma, max_weight_velocity=a.max_weight_velocity,
        max_weight_pitch=a.max_weight_pitch, r1=s.r1, r2=s.r2, gain_change_rule=s.gain_change.rule,
        max_gain_change=s.gain_change.max_per_step, min_gains=Gains(f.ku, f.kq, f.ktheta))
