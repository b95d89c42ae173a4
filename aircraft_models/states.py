"""Named states and controls exchanged at module boundaries.

Inside loops the harness uses floats and arrays; these named tuples are what plants,
controllers and results hand each other. Units are radians and feet/second
inside the harness; degrees appear only at the scenario and results boundary.
"""
from __future__ import annotations

from typing import NamedTuple

__all__ = ["Controls", "LongitudinalState", "Observation"]


class LongitudinalState(NamedTuple):
    """Rigid-body longitudinal state, body axes (W positive down)."""

    U: float  # forward velocity, ft/s
    W: float  # vertical velocity, ft/s
    Q: float  # pitch rate, rad/s
    theta: float  # pitch angle, rad


class Controls(NamedTuple):
    """Surface and engine values (commanded or achieved)."""

    elevator: float  # rad, trailing edge down positive
    thrust: float  # lbf


class Observation(NamedTuple):
    """What a controller may sense after a plant step."""

    state: LongitudinalState
    Udot: float  # ft/s^2, body-axis forward acceleration
    Qdot: float  # rad/s^2
    controls: Controls  # achieved surface deflection and thrust
