"""The controller interface shared by NDI, SNAC, SNAC-NDI and their adaptive variants.

A controller is built once per run, ``reset`` with the model it believes (an
:class:`~aircraft_models.affine.AffineModel` about the trim) and the first
observation, then called every control step with the sensed state and the
reference. It returns physical commands (elevator rad, thrust lbf). It never
sees the plant or its failures.
"""
from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

from aircraft_models.affine import AffineModel
from aircraft_models.states import Controls, Observation


class Reference(NamedTuple):
    """Commanded outputs (physical): forward velocity ft/s and pitch angle rad."""

    U: float
    theta: float


class Gains(NamedTuple):
    """NDI gains of Eqs. (20) and (23)."""

    ku: float
    kq: float
    ktheta: float


@runtime_checkable
class Controller(Protocol):
    name: str
    #: names of the values :meth:`telemetry` returns, logged every step
    telemetry_names: tuple[str, ...]

    def reset(self, model: AffineModel, observation: Observation) -> None: ...

    def update(self, t: float, obs: Observation, ref: Reference, dt: float) -> Controls: ...

    def set_model(self, model: AffineModel) -> None:
        """Replace the controller's model mid-run (a model-error failure)."""

    def telemetry(self) -> tuple[float, ...]: ...
