"""Controller names a scenario may list, and how each is built.

A scenario entry is a name, optionally with a suffix adding an adaptive bias corrector
(Eqs. 38-39, :mod:`controllers.bias_corrector`):

==================  ==========================================================================
suffix              corrector
==================  ==========================================================================
``+abc``            the default: modelling error from the accelerations the controllers' model
                    predicts for the achieved elevator and the engine's expected thrust (hedged)
``+abc_desired``    Eq. (39) as the paper writes it: previous desired minus measured acceleration
==================  ==========================================================================

e.g. ``ndi``, ``ndi+abc``, ``snac_ndi+abc_desired``. New controllers register a factory here.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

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
    gain_change_rule: str = "clip"
    max_gain_change: float = 0.5
    min_gains: Gains = Gains(0.1, 0.5, 1.0)
    reference_model: str = "commanded"
    max_weight_velocity: float = 20.0
    max_weight_pitch: float = 200.0
    dt_s: float = 0.01


Factory = Callable[[ControllerSettings, bool, str], Controller]
_FACTORIES: dict[str, Factory] = {}
_NOT_ADAPTIVE: set[str] = set()
_USES_CRITIC: set[str] = set()
ADAPTIVE_SUFFIX = "+abc"
#: suffix -> modelling error of the bias corrector it adds (longest first, for parsing)
CORRECTORS = {"+abc_desired": "desired_acceleration", "+abc": "achieved_controls"}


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


def corrector_kind(entry: str) -> str:
    """The modelling error of ``entry``'s bias corrector, or "" for none."""
    base = entry.split("+", 1)[0]
    return CORRECTORS.get(entry[len(base):], "")


def parse(entry: str) -> tuple[str, bool]:
    """'snac_ndi+abc' -> ('snac_ndi', True). Raises ValueError for an unknown name."""
    _load_builtin()
    base, _, suffix = entry.partition("+")
    if base not in _FACTORIES or (suffix and "+" + suffix not in CORRECTORS):
        raise ValueError(f"unknown controller {entry!r}; known: {', '.join(sorted(_FACTORIES))} "
                         f"(append {' or '.join(map(repr, reversed(CORRECTORS)))} for adaptation)")
    if suffix and base in _NOT_ADAPTIVE:
        adaptable = sorted(set(_FACTORIES) - _NOT_ADAPTIVE)
        raise ValueError(f"controller {entry!r} cannot be built: {base} has no adaptive variant "
                         f"({' or '.join(map(repr, reversed(CORRECTORS)))} apply to {', '.join(adaptable)})")
    return base, bool(suffix)


def build(entry: str, settings: ControllerSettings) -> Controller:
    base, adaptive = parse(entry)
    return _FACTORIES[base](settings, adaptive, entry)


def _ndi(settings: ControllerSettings, adaptive: bool, label: str) -> Controller:
    from .ndi import NDIController

    return NDIController(settings.gains, settings.inverse, settings.pitch_rate_feedback,
                         adaptation=bias_corrector(settings, label) if adaptive else None, name=label)


def bias_corrector(settings: ControllerSettings, entry: str = ADAPTIVE_SUFFIX):
    """The adaptive bias corrector named by ``entry``'s suffix (None without one)."""
    from .bias_corrector import AchievedControlsCorrector, DesiredAccelerationCorrector

    kind = corrector_kind(entry)
    if kind == "desired_acceleration":
        return DesiredAccelerationCorrector(settings.learning_rate_velocity, settings.learning_rate_pitch,
                                            settings.sigma)
    if kind == "achieved_controls":
        from aircraft_models.actuators import Actuators

        return AchievedControlsCorrector(Actuators(settings.aircraft.actuators), settings.learning_rate_velocity,
                                         settings.learning_rate_pitch, settings.sigma,
                                         settings.max_weight_velocity, settings.max_weight_pitch)
    return None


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
