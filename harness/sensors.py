"""Sensors: what the controllers see of the plant's state.

Each ``sensors:`` entry acts on one signal from ``after_s`` on, in the signal's
own units (U, W ft/s; Q deg/s; theta deg; Udot ft/s^2; Qdot deg/s^2):

    sensed(t) = quantise(true(t - delay_s) + bias + noise_sigma * n(t), quantum)

``delay_s`` is rounded to whole control steps (the true signal is sampled once a
step); before the run has that much history the first sample is held. ``n`` is
white, unit-variance, drawn from the run's seeded generator for this signal.
The plant keeps the true state; only the controller sees the sensed one.

Air data (:func:`air_data`): in wind the controllers sense U and W air-relative, as an
aircraft's air-data system measures airspeed and angle of attack, and Q, theta, Udot, Qdot
inertially (rate gyros, attitude reference, accelerometers). The sensor errors above act on
those air-relative values. Without wind air-relative and inertial are the same.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from aircraft_models.states import LongitudinalState, Observation

#: signal -> (unit of the scenario entry, factor from the harness's internal unit to it, logged channel)
SIGNALS: dict[str, tuple[str, float, str]] = {
    "U": ("ft/s", 1.0, "U_sensed_fps"),
    "W": ("ft/s", 1.0, "W_sensed_fps"),
    "Q": ("deg/s", math.degrees(1.0), "Q_sensed_dps"),
    "theta": ("deg", math.degrees(1.0), "theta_sensed_deg"),
    "Udot": ("ft/s^2", 1.0, "Udot_sensed_fps2"),
    "Qdot": ("deg/s^2", math.degrees(1.0), "Qdot_sensed_dps2"),
}


class SensorSpec(BaseModel):
    """One signal's sensor errors, in the signal's units."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    signal: Literal["U", "W", "Q", "theta", "Udot", "Qdot"]
    bias: float = Field(0.0, description="added offset, signal units")
    noise_sigma: Annotated[float, Field(ge=0, description="white-noise standard deviation, signal units")] = 0.0
    delay_s: Annotated[float, Field(ge=0, le=5, description="transport delay, s")] = 0.0
    quantum: Annotated[float, Field(ge=0, description="resolution (0: none), signal units")] = 0.0
    after_s: Annotated[float, Field(ge=0, description="onset, s")] = 0.0


class _Channel:
    __slots__ = ("specs", "history", "rngs", "scale", "index")

    def __init__(self, specs: list[SensorSpec], scale: float, index: int, dt_s: float,
                 seeds: list[np.random.SeedSequence]) -> None:
        self.specs = [(s, int(round(s.delay_s / dt_s))) for s in specs]
        depth = max((d for _, d in self.specs), default=0)
        self.history: deque[float] = deque(maxlen=depth + 1)
        self.rngs = [np.random.default_rng(sd) for sd in seeds]
        self.scale, self.index = scale, index

    def sense(self, t: float, true_value: float) -> float:
        """The sensed value in signal units, from the true one in harness units."""
        v_true = true_value * self.scale
        h = self.history
        h.append(v_true)
        v = v_true
        for (s, delay), rng in zip(self.specs, self.rngs):
            noise = rng.standard_normal() if s.noise_sigma > 0 else 0.0  # drawn every step: onset-independent
            if t + 1e-9 < s.after_s:
                continue
            if delay:
                v = h[-1 - delay] if len(h) > delay else h[0]
            v = v + s.bias + s.noise_sigma * noise
            if s.quantum > 0:
                v = s.quantum * round(v / s.quantum)
        return v


def air_data(obs: Observation, wind_body: tuple[float, float]) -> Observation:
    """``obs`` with U, W air-relative: ``U - u_wind``, ``W - w_wind`` (body axes, ft/s).

    The controllers' model (Eqs. 6-7) computes airspeed, angle of attack and dynamic pressure
    from the U, W it is given, and the plant's aerodynamics (Eqs. 1-2) use the air-relative
    velocity; fed the inertial U, W in a vertical gust the inversion works at the wrong alpha.
    """
    u, w = wind_body
    if u == 0.0 and w == 0.0:
        return obs
    s = obs.state
    return Observation(LongitudinalState(s.U - u, s.W - w, s.Q, s.theta), obs.Udot, obs.Qdot, obs.controls)


class SensorStage:
    """The sensors of one run: ``sense(t, obs)`` is the observation the controller gets.

    The random stream of each entry is ``SeedSequence(seed, spawn_key=(1, i))``
    (i: the entry's index), fixed by the scenario and its seed.
    """

    def __init__(self, specs: Sequence[SensorSpec], dt_s: float, seed: int) -> None:
        by_signal: dict[str, list[tuple[int, SensorSpec]]] = {}
        for i, s in enumerate(specs):
            by_signal.setdefault(s.signal, []).append((i, s))
        order = list(SIGNALS)
        self.channels: dict[str, _Channel] = {}
        for sig, entries in by_signal.items():
            seeds = [np.random.SeedSequence(seed, spawn_key=(1, i)) for i, _ in entries]
            self.channels[sig] = _Channel([s for _, s in entries], SIGNALS[sig][1], order.index(sig), dt_s, seeds)
        self.sensed: dict[str, float] = {}

    def __bool__(self) -> bool:
        return bool(self.channels)

    def sense(self, t: float, obs: Observation) -> Observation:
        s = obs.state
        values = [s.U, s.W, s.Q, s.theta, obs.Udot, obs.Qdot]
        for sig, ch in self.channels.items():
            v = ch.sense(t, values[ch.index])
            self.sensed[SIGNALS[sig][2]] = v
            values[ch.index] = v / ch.scale
        return Observation(LongitudinalState(*values[:4]), values[4], values[5], obs.controls)

    def record(self) -> dict[str, float]:
        """The last sensed values, by logged channel name (signal units)."""
        return dict(self.sensed)
