"""Plants a scenario may fly on, and how each is built: one explicit table.

A new plant is its module (a class with the :class:`aircraft_models.plant.Plant` interface and a
factory) plus one row of :data:`PLANTS`. The row names its factory as ``"module:function"``, imported
only when that plant is built, so the analytic path never imports JSBSim. The table's names are the
values the scenario schema accepts for ``plant`` (:data:`PlantName`, also a regression suite's
``plants``) and the choices of every ``--plant`` option (:func:`names`).

A factory is ``factory(aircraft, scenario) -> Plant``: ``aircraft`` the data the controllers model
(:func:`model_aircraft`), ``scenario`` the :class:`~harness.scenario.Scenario` flown, or None for a
plant built outside a scenario (``harness trim``) with the plant's own defaults.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import AfterValidator, Field

if TYPE_CHECKING:
    from aircraft_models.aircraft import AircraftData
    from aircraft_models.plant import Plant

__all__ = ["DEFAULT_PLANT", "PLANTS", "PlantEntry", "PlantName", "check_plant", "entry", "make_plant",
           "model_aircraft", "names"]

#: ``factory(aircraft, scenario or None) -> Plant``; the scenario is typed Any here because the schema
#: (harness/scenario.py) imports this module
PlantFactory = Callable[["AircraftData", Any], "Plant"]


@dataclass(frozen=True)
class PlantEntry:
    """One row of the plant table."""

    factory: str | PlantFactory  #: ``"module:function"`` (imported when built) or the callable itself
    #: the scenario field naming the aircraft data the controllers model on this plant
    model_field: Literal["aircraft", "jsbsim_aircraft"] = "aircraft"
    #: True for the paper's own analytic aircraft: its printed costs and a scenario's ``cost_reference``
    #: apply (they are for that aircraft, not another plant's)
    paper: bool = False

    def load(self) -> PlantFactory:
        """The factory, imported on first use."""
        if callable(self.factory):
            return self.factory
        module, _, attr = self.factory.partition(":")
        return getattr(importlib.import_module(module), attr)


def analytic_plant(aircraft: AircraftData, sc: Any = None) -> Plant:
    """The paper's analytic plant (Eqs. 1-2, 40-41) of ``aircraft``."""
    from aircraft_models.analytic import AnalyticPlant

    return AnalyticPlant(aircraft)


def jsbsim_plant(aircraft: AircraftData, sc: Any = None) -> Plant:
    """JSBSim's FDM that ``aircraft`` names (``jsbsim_model``), stepping at the scenario's
    ``jsbsim.fdm_rate_hz`` under its control step ``dt_s``."""
    from aircraft_models.jsbsim.plant import JSBSimPlant

    if sc is None:
        return JSBSimPlant.for_model(aircraft)
    return JSBSimPlant.for_model(aircraft, control_dt_s=sc.dt_s, fdm_rate_hz=sc.jsbsim.fdm_rate_hz)


#: the plants, by the name a scenario's ``plant`` and ``--plant`` give
PLANTS: dict[str, PlantEntry] = {
    "analytic": PlantEntry("harness.plants:analytic_plant", paper=True),
    "jsbsim": PlantEntry("harness.plants:jsbsim_plant", model_field="jsbsim_aircraft"),
}
#: the plant of a scenario that names none
DEFAULT_PLANT = "analytic"


def names() -> tuple[str, ...]:
    """The plant names, in table order: the choices of every ``--plant``."""
    return tuple(PLANTS)


def entry(name: str) -> PlantEntry:
    """The row of plant ``name``; raises ValueError naming the known plants for another name."""
    try:
        return PLANTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown plant {name!r}; known: {', '.join(names())}") from None


def check_plant(name: str) -> str:
    """``name`` if it is a plant of the table (the scenario schema's validator), else ValueError."""
    entry(name)
    return name


#: a plant name as the schemas take it: a string that must be a row of :data:`PLANTS`
PlantName = Annotated[str, AfterValidator(check_plant), Field(description=(
    "the plant flown: a name of harness/plants.py PLANTS (analytic: the paper's Eqs. 1-2; jsbsim: JSBSim's FDM)"))]


def make_plant(kind: str, aircraft: AircraftData, sc: Any = None) -> Plant:
    """A fresh plant of kind ``kind`` modelling ``aircraft``, set up for scenario ``sc`` if given."""
    return entry(kind).load()(aircraft, sc)


def model_aircraft(sc: Any, kind: str) -> str:
    """The aircraft data (a name or path) the controllers of scenario ``sc`` model on plant ``kind``."""
    return getattr(sc, entry(kind).model_field)
