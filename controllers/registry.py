"""Controller names a scenario may list, and how each is built: one explicit table.

A scenario entry is a name, optionally with a suffix adding an adaptive bias corrector
(Eqs. 38-39, :mod:`controllers.bias_corrector`):

==================  ==========================================================================
suffix              corrector
==================  ==========================================================================
``+abc``            the default: modelling error from the accelerations the controllers' model
                    predicts for its commands passed through the actuators it knows (rate
                    limiter, servo, travel limits; engine lag): sees offsets, effectiveness,
                    thrust, c.g., mass and inertia errors, not the actuators' lag
``+abc_achieved``   modelling error from the achieved (sensed) elevator and the engine's expected
                    thrust: blind to an elevator offset (the issue-13 default)
``+abc_desired``    Eq. 39 as the paper writes it: previous desired minus measured acceleration
==================  ==========================================================================

e.g. ``ndi``, ``ndi+abc``, ``snac_ndi+abc_achieved``, ``snac_ndi+abc_desired``.

The built-in controllers are the rows of :data:`CONTROLLERS`; each names its factory as
``"module:function"``, imported only when that controller is built (so this module imports no
controller, and no controller imports it). Another installed package adds controllers through
the entry-point group :data:`ENTRY_POINT_GROUP`: each entry point is named as the controller and
loads a :class:`ControllerEntry` (or a bare factory, then adaptive and without a critic), e.g. in
its pyproject.toml::

    [project.entry-points."snac_ndi_harness.controllers"]
    my_ctrl = "my_package.controllers:ENTRY"

A factory is ``factory(settings, adaptation, label) -> Controller``: ``adaptation`` is the bias
corrector the entry's suffix asks for (None without one), ``label`` the entry as listed.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from .base import Controller, ControllerSettings

__all__ = ["CONTROLLERS", "CORRECTORS", "ENTRY_POINT_GROUP", "ControllerEntry", "ControllerSettings",
           "bias_corrector", "build", "corrector_kind", "parse", "uses_critic"]

Factory = Callable[[ControllerSettings, Any, str], Controller]


@dataclass(frozen=True)
class ControllerEntry:
    """One row of the controller table."""

    factory: str | Factory  #: ``"module:function"`` (imported when built) or the callable itself
    adaptive: bool = True  #: False if it has no '+abc' variant
    critic: bool = False  #: True if it flies a trained SNAC critic (its file and hash go with every result)

    def load(self) -> Factory:
        """The factory: the callable itself, or ``"module:function"`` imported now."""
        if callable(self.factory):
            return self.factory
        module, _, attr = self.factory.partition(":")
        return getattr(importlib.import_module(module), attr)


#: the built-in controllers
CONTROLLERS: dict[str, ControllerEntry] = {
    "ndi": ControllerEntry("controllers.ndi:from_settings"),
    "snac": ControllerEntry("controllers.snac:snac_from_settings", adaptive=False, critic=True),
    "lqr": ControllerEntry("controllers.snac:lqr_from_settings", adaptive=False),
    # the three readings of Sec. III.C step 3 (controllers/snac_ndi.py)
    "snac_ndi": ControllerEntry("controllers.snac_ndi:commanded_from_settings", critic=True),
    "snac_ndi_offset": ControllerEntry("controllers.snac_ndi:offset_from_settings", critic=True),
    "snac_ndi_sensed": ControllerEntry("controllers.snac_ndi:sensed_from_settings", critic=True),
}
#: entry-point group through which other packages add controllers
ENTRY_POINT_GROUP = "snac_ndi_harness.controllers"
#: suffix -> modelling error of the bias corrector it adds (longest first, for parsing)
CORRECTORS = {"+abc_desired": "desired_acceleration", "+abc_achieved": "achieved_controls",
              "+abc": "commanded_controls"}


@lru_cache(maxsize=1)
def _table() -> dict[str, ControllerEntry]:
    """The built-in table, then the installed entry points (a built-in name is not overridden)."""
    from importlib.metadata import entry_points

    table = dict(CONTROLLERS)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in table:
            continue
        obj = ep.load()
        table[ep.name] = obj if isinstance(obj, ControllerEntry) else ControllerEntry(obj)
    return table


def uses_critic(entry: str) -> bool:
    """Whether the controller ``entry`` names flies a trained SNAC critic."""
    return _table()[parse(entry)[0]].critic


def corrector_kind(entry: str) -> str:
    """The modelling error of ``entry``'s bias corrector, or "" for none."""
    base = entry.split("+", 1)[0]
    return CORRECTORS.get(entry[len(base):], "")


def parse(entry: str) -> tuple[str, bool]:
    """'snac_ndi+abc' -> ('snac_ndi', True). Raises ValueError for an unknown name."""
    table = _table()
    base, _, suffix = entry.partition("+")
    if base not in table or (suffix and "+" + suffix not in CORRECTORS):
        raise ValueError(f"unknown controller {entry!r}; known: {', '.join(sorted(table))} "
                         f"(append {' or '.join(map(repr, reversed(CORRECTORS)))} for adaptation)")
    if suffix and not table[base].adaptive:
        adaptable = sorted(n for n, e in table.items() if e.adaptive)
        raise ValueError(f"controller {entry!r} cannot be built: {base} has no adaptive variant "
                         f"({' or '.join(map(repr, reversed(CORRECTORS)))} apply to {', '.join(adaptable)})")
    return base, bool(suffix)


def build(entry: str, settings: ControllerSettings) -> Controller:
    """The controller ``entry`` names, with its bias corrector if the entry has a suffix.

    Parameters
    ----------
    entry : str
        A scenario's controller entry (``ndi``, ``snac_ndi+abc``...).
    settings : ControllerSettings
        The scenario's options (:func:`harness.run.controller_settings`).

    Returns
    -------
    Controller
        A new controller, not yet reset.
    """
    base, adaptive = parse(entry)
    return _table()[base].load()(settings, bias_corrector(settings, entry) if adaptive else None, entry)


def bias_corrector(settings: ControllerSettings, entry: str):
    """The adaptive bias corrector named by ``entry``'s suffix (None without one)."""
    from .bias_corrector import AchievedControlsCorrector, CommandedControlsCorrector, DesiredAccelerationCorrector

    kind = corrector_kind(entry)
    if kind == "desired_acceleration":
        return DesiredAccelerationCorrector(settings.learning_rate_velocity, settings.learning_rate_pitch,
                                            sigma=settings.sigma)
    if kind in ("achieved_controls", "commanded_controls"):
        from aircraft_models.actuators import Actuators

        cls = CommandedControlsCorrector if kind == "commanded_controls" else AchievedControlsCorrector
        return cls(Actuators(settings.aircraft.actuators), settings.learning_rate_velocity,
                                         settings.learning_rate_pitch, sigma=settings.sigma,
                                         max_weight_velocity=settings.max_weight_velocity,
                                         max_weight_pitch=settings.max_weight_pitch)
    return None
