"""Controller names a scenario may list, and how each is built.

A scenario entry is a name, optionally with ``+abc`` to add the adaptive bias
corrector (Eqs. 38-39): ``ndi``, ``ndi+abc``, ``snac_ndi+abc``... New controllers
register a factory here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from aircraft_models.aircraft import AircraftData

from .base import Controller, Gains


@dataclass(frozen=True)
class ControllerSettings:
    """What a factory may use: the scenario's gains and options, and the controller's
    model of the aircraft (its data file, not the plant)."""

    aircraft: AircraftData
    gains: Gains
    inverse: str = "exact"
    pitch_rate_feedback: str = "eq34"
    learning_rate_velocity: float = 0.01
    learning_rate_pitch: float = 0.13
    sigma: float = 1e-4
    r1: float = 10.0
    r2: float = 1.0
    max_gain_change: float = 0.5
    dt_s: float = 0.01


Factory = Callable[[ControllerSettings, bool, str], Controller]
_FACTORIES: dict[str, Factory] = {}
_NOT_ADAPTIVE: set[str] = set()
_USES_CRITIC: set[str] = {"snac_ndi", "snac_ndi_sensed"}  # registered in snac_ndi.py, which loads a critic
ADAPTIVE_SUFFIX = "+abc"


def register(name: str, factory: Factory, *, adaptive: bool = True, critic: bool = False) -> None:
    """Add a controller; ``adaptive=False`` if it has no '+abc' variant, ``critic=True`` if it flies
    a trained SNAC critic (its file and hash are then recorded with every result)."""
    _FACTORIES[name] = factory
    if not adaptive:
        _NOT_ADAPTIVE.add(name)
    if critic:
        _USES_CRITIC.add(name)


def uses_critic(entry: str) -> bool:
    """Whether the controller ``entry`` names flies a trained SNAC critic."""
    return parse(entry)[0] in _USES_CRITIC


def available() -> list[str]:
    _load_builtin()
    return sorted(_FACTORIES)


def parse(entry: str) -> tuple[str, bool]:
    """'snac_ndi+abc' -> ('snac_ndi', True). Raises ValueError for an unknown name."""
    _load_builtin()
    base, adaptive = (entry[: -len(ADAPTIVE_SUFFIX)], True) if entry.endswith(ADAPTIVE_SUFFIX) else (entry, False)
    if base not in _FACTORIES:
        raise ValueError(f"unknown controller {entry!r}; known: {', '.join(sorted(_FACTORIES))} "
                         f"(append {ADAPTIVE_SUFFIX!r} for adaptation)")
    if adaptive and base in _NOT_ADAPTIVE:
        adaptable = sorted(set(_FACTORIES) - _NOT_ADAPTIVE)
        raise ValueError(f"controller {entry!r} cannot be built: {base} has no adaptive variant "
                         f"({ADAPTIVE_SUFFIX!r} applies to {', '.join(adaptable)})")
    return base, adaptive


def build(entry: str, settings: ControllerSettings) -> Controller:
    base, adaptive = parse(entry)
    return _FACTORIES[base](settings, adaptive, entry)


def _ndi(settings: ControllerSettings, adaptive: bool, label: str) -> Controller:
    from .ndi import NDIController

    return NDIController(settings.gains, settings.inverse, settings.pitch_rate_feedback,
                         adaptation=bias_corrector(settings) if adaptive else None, name=label)


def bias_corrector(settings: ControllerSettings):
    """The adaptive bias corrector of a '+abc' controller."""
    from .abc import BiasCorrector

    return BiasCorrector(settings.learning_rate_velocity, settings.learning_rate_pitch, settings.sigma)


_loaded = False


def _load_builtin() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    register("ndi", _ndi)
    # controllers that live in their own modules register themselves on import (here, not at the
    # top: they import this module)
    from . import snac, snac_ndi  # noqa: F401
