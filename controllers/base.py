"""The controller interface shared by NDI, SNAC, SNAC-NDI and their adaptive variants.

A controller is built once per run, ``reset`` with the model it believes (an
:class:`~aircraft_models.affine.AffineModel` about the trim) and the first
observation, then called every control step with the sensed state and the
reference. It returns physical commands (elevator rad, thrust lbf). It never
sees the plant or its failures.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol, runtime_checkable

from aircraft_models.affine import AffineModel
from aircraft_models.aircraft import AircraftData
from aircraft_models.states import Controls, Observation

__all__ = ["Controller", "ControllerSettings", "Gains", "QC_PAPER", "RC_PAPER", "Reference"]

#: the weights of Sec. V: diag Qc (U, W, Q, theta) and diag Rc (elevator, thrust), the same numbers for
#: the normalised cost SNAC minimises (Eq. 13) and the physical cost every run is scored by (Eq. 42)
QC_PAPER: tuple[float, float, float, float] = (2.5, 0.0, 0.0, 2.5)
RC_PAPER: tuple[float, float] = (2.5, 2.5)


class Reference(NamedTuple):
    """Commanded outputs (physical): forward velocity ft/s and pitch angle rad."""

    U: float
    theta: float


class Gains(NamedTuple):
    """NDI gains of Eqs. 20, 23."""

    ku: float
    kq: float
    ktheta: float


@runtime_checkable
class Controller(Protocol):
    """What the simulation loop needs from a controller (module docstring): ``reset`` once per run,
    ``update`` every control step, ``telemetry`` logged after it.
    """

    name: str
    #: names of the values :meth:`telemetry` returns, logged every step
    telemetry_names: tuple[str, ...]

    def reset(self, model: AffineModel, observation: Observation) -> None:
        """Start a run believing ``model`` (the controllers' :class:`~aircraft_models.affine.AffineModel`
        about the trim), from the first sensed ``observation``; clears every adaptive state.
        """

    def update(self, t: float, obs: Observation, ref: Reference, dt: float) -> Controls:
        """The command for this control step.

        Parameters
        ----------
        t : float
            Time, s.
        obs : Observation
            The sensed state, accelerations and achieved controls after the last plant step.
        ref : Reference
            The commanded outputs in force at ``t``.
        dt : float
            The control step, s.

        Returns
        -------
        Controls
            Elevator (rad) and thrust (lbf) commands.
        """

    def set_model(self, model: AffineModel) -> None:
        """Replace the controller's model mid-run (a model-error failure)."""

    def telemetry(self) -> tuple[float, ...]:
        """The values named by :attr:`telemetry_names` after the last :meth:`update` (gains, weights...)."""


@dataclass(frozen=True)
class ControllerSettings:
    """What a factory may use: the scenario's gains and options, and the controller's
    model of the aircraft (its data file, not the plant).

    No defaults here: the scenario schema (harness/scenario.py) holds the only ones, and
    ``harness.run.controller_settings`` is the one path from a scenario to these settings.
    """

    # compared, not hashed: settings are a memo's key every run (harness.run), and the aircraft data's hash walks
    # all its fields; settings that differ only in it are told apart by equality
    aircraft: AircraftData = field(hash=False)
    gains: Gains
    inverse: str
    pitch_rate_feedback: str
    learning_rate_velocity: float
    learning_rate_pitch: float
    sigma: float
    r1: float
    r2: float
    gain_change_rule: str
    max_gain_change: float
    min_gains: Gains
    max_weight_velocity: float
    max_weight_pitch: float
