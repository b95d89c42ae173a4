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
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from aircraft_models.jit import kernel
from aircraft_models.states import LongitudinalState, Observation

__all__ = ["SIGNALS", "SPEC_COLUMNS", "SensorSpec", "SensorStage", "air_data", "sensor_chain_kernel", "spec_rows"]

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

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)  # strict: "0.5" is not a number

    signal: Literal["U", "W", "Q", "theta", "Udot", "Qdot"]
    bias: float = Field(0.0, description="added offset, signal units")
    noise_sigma: Annotated[float, Field(ge=0, description="white-noise standard deviation, signal units")] = 0.0
    delay_s: Annotated[float, Field(ge=0, le=5, description="transport delay, s")] = 0.0
    quantum: Annotated[float, Field(ge=0, description="resolution (0: none), signal units")] = 0.0
    after_s: Annotated[float, Field(ge=0, description="onset, s")] = 0.0


#: a sensor entry as :func:`sensor_chain_kernel` reads it: one row per entry of a signal, in order
SPEC_COLUMNS = ("bias", "noise_sigma", "delay_steps", "quantum", "after_s")


@kernel
def sensor_chain_kernel(t, ring, count, specs, noise):
    """The sensed value of one signal at ``t`` (module docstring): its entries ``specs`` (rows of
    :data:`SPEC_COLUMNS`) applied in order to the true values, ``ring`` holding the last ``count``
    (signal units; element ``i`` at ``i % len(ring)``, the newest is this step's), ``noise`` this
    step's unit draw of each entry. An entry before its onset changes nothing; a delay reads the true
    signal ``delay_steps`` samples back (the first sample until there are that many)."""
    return channel_sensed_kernel(t, ring.reshape((1, ring.shape[0])), 0, count,
                                 specs.reshape((1, specs.shape[0], specs.shape[1])), specs.shape[0],
                                 noise.reshape((1, noise.shape[0], 1)), 0)


@kernel
def channel_sensed_kernel(t, rings, c, count, specs, n_specs, noise, k):
    """:func:`sensor_chain_kernel` of channel ``c`` of a compiled loop's tables, indexed in place (a view of
    each table a channel a step cost as much as the chain): ``rings[c]`` its ring, its first ``n_specs``
    entries ``specs[c]``, the draws ``noise[c, :, k]``."""
    size = rings.shape[1]
    j = count - 1
    v = rings[c, j if j < size else j % size]  # a compiled loop's ring holds the whole run: no division
    for i in range(n_specs):
        if t + 1e-9 < specs[c, i, 4]:
            continue
        delay = int(specs[c, i, 2])
        if delay > 0:
            j = count - 1 - delay if count > delay else 0
            v = rings[c, j if j < size else j % size]
        v = v + specs[c, i, 0] + specs[c, i, 1] * noise[c, i, k]
        if specs[c, i, 3] > 0:
            v = specs[c, i, 3] * round(v / specs[c, i, 3])
    return v


class _Channel:
    __slots__ = ("specs", "ring", "count", "rngs", "noise", "scale", "index", "seed", "keys", "first")

    def __init__(self, specs: list[SensorSpec], scale: float, index: int, dt_s: float, seed: int, keys: list[int],
                 first: np.ndarray | None = None) -> None:
        self.specs = spec_rows(specs, dt_s)
        self.ring = np.zeros(int(self.specs[:, 2].max()) + 1)  # the deepest delay's history
        self.count = 0
        self.seed, self.keys, self.first = seed, keys, first
        self.rngs: list[np.random.Generator] | None = None  # made on first use (generators)
        self.noise = np.zeros(len(specs))
        self.scale, self.index = scale, index

    def generators(self) -> list[np.random.Generator]:
        """Each entry's generator (its stream ``SeedSequence(seed, spawn_key=(1, key))``), made on first use; past
        the first call's draws when those came from ``first`` (a compiled run's tables had them: the next
        controller's start needs no generator)."""
        if self.rngs is None:
            self.rngs = [np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(1, i))) for i in self.keys]
            if self.first is not None and self.count > 0:
                for i, rng in enumerate(self.rngs):
                    if self.specs[i, 1] > 0:
                        rng.standard_normal()
        return self.rngs

    def sense(self, t: float, true_value: float) -> float:
        """The sensed value in signal units, from the true one in harness units."""
        self.ring[self.count % len(self.ring)] = true_value * self.scale
        self.count += 1
        if self.count == 1 and self.first is not None:
            self.noise[:] = self.first
        else:
            for i, rng in enumerate(self.generators()):  # drawn every step: onset-independent
                self.noise[i] = rng.standard_normal() if self.specs[i, 1] > 0 else 0.0
        return sensor_chain_kernel(t, self.ring, self.count, self.specs, self.noise)


def spec_rows(specs: Sequence[SensorSpec], dt_s: float) -> np.ndarray:
    """A signal's entries as :func:`sensor_chain_kernel`'s rows; delays rounded to whole control steps."""
    return np.array([(s.bias, s.noise_sigma, int(round(s.delay_s / dt_s)), s.quantum, s.after_s) for s in specs],
                    dtype=float)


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


@dataclass(frozen=True)
class SensorTables:
    """A run's sensors as a compiled loop reads them (:func:`sensor_chain_kernel` per channel).

    ``channels`` (c, 3): per sensed signal its index in (U, W, Q, theta, Udot, Qdot), the factor
    to the signal's units and its number of entries; ``entries`` (c, width, 5): each channel's
    rows of :data:`SPEC_COLUMNS`; ``draws`` (c, width, n + 1): every sense call's unit draw of
    each entry; ``names``: the logged channel of each, in order.
    """

    channels: np.ndarray
    entries: np.ndarray
    draws: np.ndarray
    names: tuple[str, ...]


class SensorStage:
    """The sensors of one run: ``sense(t, obs)`` is the observation the controller gets.

    The random stream of each entry is ``SeedSequence(seed, spawn_key=(1, i))``
    (i: the entry's index), fixed by the scenario and its seed.
    """

    def __init__(self, specs: Sequence[SensorSpec], dt_s: float, seed: int, first: np.ndarray | None = None) -> None:
        """``first``: the first sense call's draws, as :attr:`SensorTables.draws` ``[:, :, 0]`` of these specs and
        seed holds them (the generators are then made only if it senses again, or for :meth:`tables`)."""
        by_signal: dict[str, list[tuple[int, SensorSpec]]] = {}
        for i, s in enumerate(specs):
            by_signal.setdefault(s.signal, []).append((i, s))
        order = list(SIGNALS)
        self.channels: dict[str, _Channel] = {}
        for c, (sig, entries) in enumerate(by_signal.items()):
            self.channels[sig] = _Channel([s for _, s in entries], SIGNALS[sig][1], order.index(sig), dt_s, int(seed),
                                          [i for i, _ in entries], None if first is None else first[c, :len(entries)])
        self.sensed: dict[str, float] = {}
        self.dt_s, self.calls = dt_s, 0  # calls: sense calls so far (tables reads the first one's draws)
        self.spent = False  # its generators went to tables

    def __bool__(self) -> bool:
        return bool(self.channels)

    def sense(self, t: float, obs: Observation) -> Observation:
        """The observation as the controllers see it: each configured signal through its sensor chain (the
        accelerations too); the others as they are.
        """
        if self.spent:
            raise RuntimeError("this sensor stage's generators went to a compiled loop's tables")
        self.calls += 1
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

    def tables(self, n: int) -> SensorTables:
        """This stage's sensors for a compiled loop of ``n`` steps (n + 1 sense calls): the draws are those its
        generators give :meth:`sense`, call by call, from the first. A stage that has sensed once (a run's start,
        :func:`harness.loop.simulate.start`) gives that call's draws first, then its generators' next: the same
        as a fresh stage's (a generator's draws one at a time and n at once are one stream). Its generators are
        spent after: it senses no more.

        Parameters
        ----------
        n : the run's number of steps

        Returns
        -------
        the :class:`SensorTables`

        Raises
        ------
        ValueError : the stage has sensed more than once
        """
        if self.calls > 1 or self.spent:
            raise ValueError("sensor tables need a stage that has sensed at most once "
                             f"({self.calls} times{', spent' if self.spent else ''})")
        chs = list(self.channels.items())
        width = max((len(ch.specs) for _, ch in chs), default=0)
        chans, specs = np.zeros((len(chs), 3)), np.zeros((len(chs), width, 5))
        noise = np.zeros((len(chs), width, n + 1))
        first = self.calls  # the draws already taken: 0 or 1
        for c, (_, ch) in enumerate(chs):
            chans[c] = ch.index, ch.scale, len(ch.specs)
            specs[c, :len(ch.specs)] = ch.specs
            for i, rng in enumerate(ch.generators()):
                if ch.specs[i, 1] > 0:
                    noise[c, i, 0] = ch.noise[i]  # the first call's draw (overwritten when none was taken)
                    rng.standard_normal(out=noise[c, i, first:])  # in place: no temporary a row
        self.spent = True
        return SensorTables(chans, specs, noise, tuple(SIGNALS[sig][2] for sig, _ in chs))
