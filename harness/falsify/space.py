"""The search space of a campaign: its dispersions as a box and categorical variables, in unit coordinates.

Each dispersed path of the campaign becomes one variable, read from the campaign's own schema:

- ``uniform: [low, high]`` is the box ``[low, high]``;
- ``normal`` with ``low`` and ``high`` is the box between its truncation bounds; a side without a bound, and
  a ``lognormal``, end at the distribution's :data:`TAIL` quantile (0.1% / 99.9%), through the same
  inverse CDF the campaign samples with (:meth:`harness.campaign.runner.Distribution.ppf`);
- ``choice`` and a ``grid`` path are categorical (a ``choice`` of one value is a constant);
- ``constant`` is held and ``follow`` follows, as in every campaign sample.

The optimisers see every variable in [0, 1]: a box value is ``low + u (high - low)``, a categorical one
the ``floor(u k)``-th of its ``k`` values. The nominal of a variable is the base scenario's own value when
the box or the choices hold it (the case the campaign disperses), else the box's centre (a normal's
mean, a lognormal's median) or the first choice.

A candidate is flown as a sample of :class:`Candidates`, a campaign whose sample ``k`` is the ``k``-th
simulation of the search: each sample is :func:`harness.campaign.runner.pinned` (the campaign with its paths
pinned to the candidate's values, in the campaign's schema), flown and exported by the campaign's own code
with the scenario seed of the campaign's sample 0, so the objective is a function of the searched values
alone (common random numbers for sensor noise and turbulence).
"""
from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from harness.campaign.runner import Campaign, CampaignError, pinned

__all__ = ["Candidates", "SearchSpace", "TAIL", "Variable", "search_space"]

#: where the search box of an unbounded side of a distribution ends: its 0.1% (99.9%) quantile
TAIL = 1e-3


@dataclass(frozen=True)
class Variable:
    """One searched path: a box ``[low, high]`` or a categorical of ``choices``, and its nominal value."""

    path: str
    kind: str  # "box" or "categorical"
    nominal: Any
    low: float = math.nan
    high: float = math.nan
    choices: tuple = ()
    source: str = ""  # what in the campaign made it: "uniform", "normal (truncated)", "choice", "grid", ...

    def value(self, u: float) -> Any:
        """The value at unit coordinate ``u`` (clipped to [0, 1])."""
        u = min(max(float(u), 0.0), 1.0)
        if self.kind == "box":
            return float(self.low + u * (self.high - self.low))
        return self.choices[min(int(u * len(self.choices)), len(self.choices) - 1)]

    def unit(self, value: Any) -> float:
        """The unit coordinate of ``value`` (a categorical value: the middle of its cell)."""
        if self.kind == "box":
            return float((float(value) - self.low) / (self.high - self.low))
        return (self._index(value) + 0.5) / len(self.choices)

    def _index(self, value: Any) -> int:
        for i, c in enumerate(self.choices):
            if c == value:
                return i
        raise CampaignError(f"{self.path}: {value!r} is not one of its values {list(self.choices)}")

    def moved(self, value: Any) -> float:
        """How far ``value`` is from the nominal, as a fraction of the box (a categorical: 0 or 1)."""
        if self.kind == "box":
            return abs(float(value) - float(self.nominal)) / (self.high - self.low)
        return 0.0 if value == self.nominal else 1.0

    def describe(self) -> str:
        """The variable in a phrase: ``failures.0.factor in [0.4, 0.9] (uniform)``."""
        what = (f"[{self.low:.6g}, {self.high:.6g}]" if self.kind == "box"
                else "{" + ", ".join(repr(c) for c in self.choices) + "}")
        return f"{self.path} in {what} ({self.source}; nominal {self.nominal!r})"


@dataclass(frozen=True)
class SearchSpace:
    """The campaign's searched variables, and the values every candidate holds (``constant`` paths)."""

    campaign: Campaign
    variables: tuple[Variable, ...]
    held: dict[str, Any] = field(default_factory=dict)

    @property
    def dim(self) -> int:
        """The number of searched variables."""
        return len(self.variables)

    def point(self, u: Sequence[float] | np.ndarray) -> dict[str, Any]:
        """The campaign values (by dotted path, held ones included) at unit coordinates ``u``."""
        return {**self.held, **{v.path: v.value(x) for v, x in zip(self.variables, u)}}

    def unit(self, values: dict[str, Any]) -> np.ndarray:
        """The unit coordinates of a point's values."""
        return np.array([v.unit(values[v.path]) for v in self.variables])

    def nominal(self) -> dict[str, Any]:
        """The nominal point: every variable at its nominal value."""
        return {**self.held, **{v.path: v.nominal for v in self.variables}}

    def searched(self, values: dict[str, Any]) -> dict[str, Any]:
        """Only the searched values of a point, in the variables' order."""
        return {v.path: values[v.path] for v in self.variables}


def _base_value(c: Campaign, path: str) -> Any:
    node: Any = c.base
    for part in path.split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return None
    return node


def _box(c: Campaign, path: str, d) -> tuple[float, float, float, str]:
    """(low, high, centre, source) of a continuous dispersion."""
    if d.uniform is not None:
        lo, hi = d.uniform
        return float(lo), float(hi), (lo + hi) / 2, "uniform"
    if (n := d.normal) is not None:
        lo = n.low if n.low is not None else d.ppf(np.array([TAIL]))[0]
        hi = n.high if n.high is not None else d.ppf(np.array([1 - TAIL]))[0]
        src = "normal (truncated)" if n.low is not None and n.high is not None else \
            f"normal (unbounded sides at the {TAIL:.1%} quantiles)"
        return float(lo), float(hi), float(min(max(n.mean, lo), hi)), src
    lo, hi = d.ppf(np.array([TAIL, 1 - TAIL]))
    return float(lo), float(hi), float(math.exp(d.lognormal.mu)), f"lognormal ({TAIL:.1%} to {1 - TAIL:.1%} quantiles)"


def search_space(c: Campaign) -> SearchSpace:
    """The search space of campaign ``c`` (module docstring); refused when nothing in it varies."""
    variables, held = [], {}
    for path, d in c.spec.dispersions.items():
        base = _base_value(c, path)
        kind = d.kind
        if kind == "follow":
            continue
        if kind == "constant" or (kind == "choice" and len(d.choice) == 1):
            held[path] = d.constant if kind == "constant" else d.choice[0]
            continue
        if kind == "choice":
            choices = tuple(d.choice)
            nominal = base if base in choices else choices[0]
            variables.append(Variable(path, "categorical", nominal, choices=choices, source="choice"))
            continue
        lo, hi, centre, source = _box(c, path, d)
        if not lo < hi:
            raise CampaignError(f"{c.source}: dispersions.{path}: its search box [{lo:g}, {hi:g}] is empty")
        number = isinstance(base, (int, float)) and not isinstance(base, bool) and math.isfinite(base)
        nominal = float(base) if number and lo <= base <= hi else centre
        variables.append(Variable(path, "box", nominal, lo, hi, source=source))
    for path, values in c.spec.grid.items():
        base = _base_value(c, path)
        choices = tuple(values)
        if len(choices) == 1:
            held[path] = choices[0]
            continue
        variables.append(Variable(path, "categorical", base if base in choices else choices[0], choices=choices,
                                  source="grid"))
    if not variables:
        raise CampaignError(f"{c.source}: dispersions: nothing to search (no uniform, normal, lognormal or choice "
                            "of more than one value, and no grid)")
    return SearchSpace(c, tuple(variables), held)


@dataclass(frozen=True)
class Candidates(Campaign):
    """A campaign whose sample ``k`` is simulation ``k`` of a search: ``pins[k - first]`` (a campaign pinned to
    the candidate's values, :func:`harness.campaign.runner.pinned`), flown with its sample 0's scenario seed."""

    pins: tuple[Campaign, ...] = ()
    first: int = 0

    @classmethod
    def of(cls, c: Campaign, points: Sequence[dict[str, Any]], first: int = 0) -> Candidates:
        """The candidates ``points`` (values by dotted path) of campaign ``c``, numbered from ``first``."""
        pins = tuple(pinned(c, p) for p in points)
        return cls(c.spec, c.base, c.source, c.scenario_path, c.text, pins=pins, first=first)

    def _pin(self, k: int) -> Campaign:
        if not self.first <= k < self.first + len(self.pins):
            raise CampaignError(f"{self.source}: simulation {k} is not among these candidates "
                                f"({self.first} to {self.first + len(self.pins) - 1})")
        return self.pins[k - self.first]

    @property
    def n_samples(self) -> int:
        """The simulations numbered so far (the candidates' indices run up to it)."""
        return self.first + len(self.pins)

    def identity(self, plant: str) -> str:
        """A hash of every candidate flown on ``plant`` (as :meth:`Campaign.identity`)."""
        doc = [self.first, *(p.identity(plant) for p in self.pins)]
        return hashlib.sha256(json.dumps(doc).encode()).hexdigest()

    def sample_seed(self, k: int) -> int:
        """Simulation ``k``'s scenario seed."""
        return self._pin(k).sample_seed(0)

    def values(self, k: int) -> dict[str, Any]:
        """Simulation ``k``'s values, by dotted path."""
        return self._pin(k).values(0)

    def describe(self, k: int, base_name: str, values: dict[str, Any], seed: int) -> str:
        """Simulation ``k`` in a sentence, for its exported scenario's description."""
        given = ", ".join(f"{p} = {v:.6g}" if isinstance(v, float) else f"{p} = {v!r}" for p, v in values.items())
        return (f"simulation {k} of `harness falsify` on campaign {self.spec.name} ({self.source}): the base "
                f"scenario {base_name} ({self.scenario_path}) with {given}; scenario seed {seed}")
