"""``harness campaign``: Monte Carlo dispersions and grid sweeps of one scenario.

A campaign file names a base scenario and disperses any of its fields by dotted path into the
scenario's raw mapping (``initial_offset.U_fps``, ``commands.0.size``, ``failures.0.after_s``), so
a field a newer schema adds needs no code here. Each sample is an ordinary scenario, validated by
the same schema, and is flown by :func:`harness.run.run_scenario`.

Reproducibility: sample ``k`` is grid cell ``k // samples`` crossed with draw ``r = k % samples``.
The dispersed values of draw ``r`` come from ``SeedSequence([seed, r, 1])`` (and, for Latin
hypercube sampling, the strata permutations from ``SeedSequence([seed])``), so every grid cell sees
the same draws; the scenario's own ``seed`` (sensor noise, turbulence) is the first word of
``SeedSequence([seed, k])``. Nothing depends on the worker, the executor or the order of completion.

Results are written a batch of samples at a time as they finish (``DIR/parts/*.parquet``, one file a batch,
atomically), so a killed campaign rerun with the same command flies only the missing samples, and the
results table (``results.parquet``) is written from those files a window at a time: memory stays bounded
whatever the number of samples. A few samples are validated before anything is written
(:func:`probe_samples`), the others where they fly, one batch at a time. A resume is refused when anything a
sample depends on changed since the directory was started (:func:`campaign_inputs`: the aircraft data,
the critics, the code), so its rows never mix two versions of an input. What the executors run is a
function of (campaign, sample indices, plant) -> rows (:func:`fly_samples`), a task a batch: a batched or
compiled core that flies many samples at once drops in as ``run_campaign(..., flyer=core, batch=64)``.
"""
from __future__ import annotations

import argparse
import functools
import hashlib
import importlib.util
import itertools
import json
import math
import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from harness.judge.verdicts import normalised_margin
from harness.plants import names as plant_names
from harness.scenario import KNOWN_AIRCRAFT, Scenario, ScenarioError, parse_scenario, read_yaml, validate_fields

__all__ = ["ANALYTIC_BATCH", "INVALID", "MAX_BATCH", "PARTS", "holdings", "load_results", "probe_samples",
           "write_results", "Campaign", "CampaignError", "CampaignSpec", "DIED", "Distribution", "Executor",
           "Flyer", "FollowSpec", "LognormalSpec", "MARKER", "NormalSpec", "RESERVED", "collect", "export_sample",
           "finished", "fly_samples", "load_campaign", "pinned", "prepare_out_dir", "run_campaign",
           "validate_samples", "write_sample", "campaign_inputs", "draw", "code_version", "check_workers",
           "MAX_WORKERS_PER_CORE", "CONNECT_TIMEOUT_S"]

MARKER = ".harness-campaign.json"
#: the directory of the part files, one a batch of samples flown (Parquet)
PARTS = "parts"
#: fields a dispersion may not set: the campaign owns them
RESERVED = ("seed", "controllers")


class CampaignError(ScenarioError):
    """A campaign file (or output directory) that cannot be used; one line naming the file and the field."""


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class NormalSpec(_Model):
    """A normal distribution, optionally truncated to [``low``, ``high``]."""

    mean: float
    sigma: Annotated[float, Field(gt=0)]
    low: float | None = Field(None, description="truncation: lower bound (optional)")
    high: float | None = Field(None, description="truncation: upper bound (optional)")

    @model_validator(mode="after")
    def _bounds(self) -> NormalSpec:
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ValueError("low must be below high")
        return self


class LognormalSpec(_Model):
    """X = exp(N(mu, sigma)): ``mu`` and ``sigma`` are those of ln X (numpy's convention)."""

    mu: float
    sigma: Annotated[float, Field(gt=0)]


class FollowSpec(_Model):
    """scale * (the value of another dispersed or grid path) + offset: a doublet's second step is
    ``{follow: {path: commands.0.size, scale: -1}}``."""

    path: str
    scale: float = 1.0
    offset: float = 0.0


class Distribution(_Model):
    """Exactly one of the keys."""

    uniform: tuple[float, float] | None = None
    normal: NormalSpec | None = None
    lognormal: LognormalSpec | None = None
    choice: Annotated[list[Any], Field(min_length=1)] | None = None
    constant: Any = None
    follow: FollowSpec | None = None

    @model_validator(mode="after")
    def _one(self) -> Distribution:
        given = sorted(self.model_fields_set)
        if len(given) == 1 and given[0] != "constant" and getattr(self, given[0]) is None:
            raise ValueError(f"{given[0]}: a value is required")
        if len(given) != 1:
            raise ValueError("give exactly one of uniform, normal, lognormal, choice, constant, follow "
                             f"(got {given or 'none'})")
        if self.uniform is not None and not self.uniform[0] < self.uniform[1]:
            raise ValueError("uniform: [low, high] needs low < high")
        return self

    @property
    def kind(self) -> str:
        """The distribution's key: ``uniform``, ``normal``, ``lognormal``, ``choice``, ``constant`` or ``follow``."""
        return next(iter(self.model_fields_set))

    def ppf(self, u: np.ndarray) -> list:
        """The values at the quantiles ``u`` in [0, 1) (inverse CDF), so random and Latin hypercube
        sampling share one mapping."""
        from scipy.special import ndtr, ndtri

        u = np.asarray(u, dtype=float)
        if (uni := self.uniform) is not None:
            lo, hi = uni
            return [float(v) for v in lo + u * (hi - lo)]
        if (n := self.normal) is not None:
            a = ndtr((n.low - n.mean) / n.sigma) if n.low is not None else 0.0
            b = ndtr((n.high - n.mean) / n.sigma) if n.high is not None else 1.0
            q = np.clip(a + u * (b - a), 1e-300, 1 - 1e-16)
            v = n.mean + n.sigma * ndtri(q)
            if n.low is not None or n.high is not None:  # rounding at far tails must not leave the bounds
                v = np.clip(v, n.low if n.low is not None else -np.inf, n.high if n.high is not None else np.inf)
            return [float(x) for x in v]
        if (ln := self.lognormal) is not None:
            return [float(x) for x in np.exp(ln.mu + ln.sigma * ndtri(np.clip(u, 1e-300, 1 - 1e-16)))]
        if (ch := self.choice) is not None:
            idx = np.minimum((u * len(ch)).astype(int), len(ch) - 1)
            return [ch[i] for i in idx]
        if self.follow is not None:
            return [None] * len(u)  # resolved from the followed value by Campaign.values
        return [self.constant] * len(u)


class CampaignSpec(_Model):
    """A campaign file, validated: the base scenario, the samples per grid cell, the seed and sampling, the
    dispersions and the grid by dotted path (module docstring).
    """

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    scenario: str = Field(description="the base scenario file, relative to the campaign file")
    controllers: Annotated[list[str], Field(min_length=1)] | None = Field(
        None, description="fly these instead of the scenario's controllers")
    samples: Annotated[int, Field(ge=1, le=10_000_000)]
    seed: Annotated[int, Field(ge=0)] = 0
    sampling: Literal["random", "latin_hypercube"] = "random"
    dispersions: dict[str, Distribution] = Field(default_factory=dict)
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(default_factory=dict)

    @field_validator("dispersions", "grid")
    @classmethod
    def _paths(cls, v: dict) -> dict:
        for path in v:
            parts = path.split(".")
            if not path or any(p == "" for p in parts):
                raise ValueError(f"{path!r} is not a dotted path (like initial_offset.U_fps)")
            if parts[0] in RESERVED:
                raise ValueError(f"{path!r}: {parts[0]} is set by the campaign, not dispersed")
        return v

    @model_validator(mode="after")
    def _disjoint(self) -> CampaignSpec:
        both = set(self.dispersions) & set(self.grid)
        if both:
            raise ValueError(f"paths both dispersed and on the grid: {sorted(both)}")
        for path, d in self.dispersions.items():
            if d.follow is not None:
                target = self.dispersions.get(d.follow.path)
                if d.follow.path not in self.grid and (target is None or target.follow is not None):
                    raise ValueError(f"{path}: follow.path {d.follow.path!r} is not a dispersed (non-follow) or "
                                     "grid path")
        return self


@dataclass(frozen=True)
class Campaign:
    """A validated campaign: its spec, the base scenario's raw mapping, and where they came from."""

    spec: CampaignSpec
    base: dict
    source: str  # the campaign file as the user named it
    scenario_path: str
    text: str  # the campaign file's text
    _identities: dict[str, str] = field(default_factory=dict, compare=False, repr=False)
    _seeds: dict[int, int] = field(default_factory=dict, compare=False, repr=False)
    _base_json: list[str] = field(default_factory=list, compare=False, repr=False)
    _shared: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)  # by plant: _shared_fields

    @property
    def paths(self) -> list[str]:
        """The dispersed, then the grid paths (dotted), in the file's order: the value columns of the results."""
        return list(self.spec.dispersions) + list(self.spec.grid)

    @property
    def n_cells(self) -> int:
        """Grid cells: the product of the grid's lengths (1 without a grid)."""
        return math.prod(len(v) for v in self.spec.grid.values())

    @property
    def n_samples(self) -> int:
        """Samples in all: ``samples`` per grid cell."""
        return self.spec.samples * self.n_cells

    @property
    def controllers(self) -> list[str]:
        """The controllers each sample flies: the campaign's ``controllers``, else the base scenario's."""
        return list(self.spec.controllers or self.base.get("controllers") or [])

    def identity(self, plant: str) -> str:
        """What the rows of an output directory depend on: the campaign, its base scenario, the plant."""
        if plant not in self._identities:  # asked for every sample; the campaign is frozen
            doc = {"spec": self.spec.model_dump(mode="json"), "base": self.base, "plant": plant}
            self._identities[plant] = hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()
        return self._identities[plant]

    def sample_seed(self, k: int) -> int:
        """The scenario ``seed`` of sample ``k`` (sensor noise, turbulence): from ``SeedSequence([seed, k])``."""
        seeds = self._seeds
        if k not in seeds:  # asked for by the sample's scenario and again by its rows
            if len(seeds) >= 4 * MAX_BATCH:
                seeds.clear()
            seeds[k] = int(np.random.SeedSequence([self.spec.seed, k]).generate_state(1)[0])
        return seeds[k]

    def values(self, k: int) -> dict[str, Any]:
        """The dispersed and grid values of sample ``k``, by dotted path."""
        if not 0 <= k < self.n_samples:
            raise CampaignError(f"{self.source}: sample {k} does not exist (the campaign has {self.n_samples}, "
                                f"0 to {self.n_samples - 1})")
        cell, r = divmod(k, self.spec.samples)
        out = {p: _plain(col[r]) for p, col in zip(self.spec.dispersions, _design(self))}
        if self.spec.grid:  # cell in mixed radix, the last path fastest (itertools.product's order)
            point = []
            for axis in reversed(list(self.spec.grid.values())):
                cell, i = divmod(cell, len(axis))
                point.append(axis[i])
            out.update(zip(self.spec.grid, reversed(point)))
        for path, d in self.spec.dispersions.items():
            if d.follow is not None:
                try:
                    out[path] = d.follow.scale * float(out[d.follow.path]) + d.follow.offset
                except (TypeError, ValueError):
                    raise CampaignError(f"{self.source}: dispersions.{path}: follows {d.follow.path}, whose value "
                                        f"{out[d.follow.path]!r} is not a number") from None
        return out

    def raw_scenario(self, k: int, plant: str | None = None) -> tuple[dict, dict[str, Any]]:
        """Sample ``k`` as a scenario mapping (not yet validated) and its values."""
        if not self._base_json:
            self._base_json.append(json.dumps(self.base))
        raw = json.loads(self._base_json[0])  # a deep copy of plain data, its text made once
        values = self.values(k)
        self._finish(raw, k, values, plant)
        return raw, values

    def _finish(self, raw: dict, k: int, values: dict[str, Any], plant: str | None) -> None:
        """Make ``raw`` (the base scenario's mapping, or its :data:`_SAMPLE_KEYS` and dispersed top-level keys)
        sample ``k``'s: its values set, the campaign's controllers, its name, seed and description, the
        plant."""
        for path, v in values.items():
            _set_path(raw, path, v, self.source)
        if self.spec.controllers:
            raw["controllers"] = list(self.spec.controllers)
        base_name = raw.get("name", self.spec.name)
        raw["name"] = f"{base_name}_s{k}"
        raw["seed"] = self.sample_seed(k)
        # the base's description and the paper's costs are about the base case ("the engine gives 66% of its
        # thrust"), not about this sample's dispersed values: a sample says what it is instead
        raw["description"] = self.describe(k, base_name, values, raw["seed"])
        for key in ("paper_jperf", "paper_notes"):
            raw.pop(key, None)
        if plant:
            raw["plant"] = plant

    def describe(self, k: int, base_name: str, values: dict[str, Any], seed: int) -> str:
        """The description of sample ``k``: the campaign, the base scenario and the sample's own values."""
        given = ", ".join(f"{p} = {_show(v)}" for p, v in values.items()) or "no dispersed values"
        return (f"sample {k} of campaign {self.spec.name} ({self.source}): the base scenario {base_name} "
                f"({self.scenario_path}) with {given}; scenario seed {seed}")

    def scenario(self, k: int, plant: str | None = None):
        """Sample ``k`` validated by the scenario schema; refused naming the dispersed path and value.

        The fields no dispersion touches are the same in every sample: once sample 0 is valid, they are taken
        as it validated them, and each sample validates only its own fields (those its dispersions set, its
        name, seed and description) with the scenario's validators, and its aircraft data is not read again.
        A sample that fails there is validated whole, for the error the schema gives."""
        shared = self._shared_fields(plant)
        if shared is not None:
            fields, own_json, context = shared
            values = self.values(k)
            own = json.loads(own_json)  # a deep copy of the base's fields the sample sets
            self._finish(own, k, values, plant)
            try:
                return Scenario.model_validate({**fields, **own}, context=context)
            except ValidationError:
                pass  # validated whole below, for the schema's own error
        return self.scenario_full(k, plant)

    def _shared_fields(self, plant: str | None) -> tuple[dict[str, Any], str, dict] | None:
        """(the fields of sample 0 as validated that no sample sets, the base's text of those it sets, the
        validation context), or None when sample 0 is not a valid scenario (every sample is then validated
        whole). Made once per plant."""
        key = plant or ""
        if key not in self._shared:
            try:
                sc0 = self.scenario_full(0, plant)
            except (CampaignError, ScenarioError):
                self._shared[key] = None
            else:
                dispersed = {p.split(".")[0] for p in self.paths}
                raw0, _ = self.raw_scenario(0, plant)
                fields = {f: getattr(sc0, f) for f in raw0 if f not in dispersed | set(_SAMPLE_KEYS)}
                known = {sc0.aircraft} | ({sc0.jsbsim_aircraft} if "jsbsim_aircraft" in raw0 else set())
                # of the keys a sample sets itself, those _finish may leave as the base has them (its seed, its
                # description and the paper's costs it always replaces)
                own = {f: self.base[f] for f in dispersed | {"name", "controllers", "plant"} if f in self.base}
                self._shared[key] = (fields, json.dumps(own), {KNOWN_AIRCRAFT: frozenset(known)})
        return self._shared[key]

    def scenario_full(self, k: int, plant: str | None = None):
        """Sample ``k`` validated whole, every field from its mapping (:meth:`scenario` without the shared
        fields)."""
        raw, values = self.raw_scenario(k, plant)
        try:
            return parse_scenario(raw, "")
        except ScenarioError as exc:
            raise self._invalid(k, values, exc) from None

    def _invalid(self, k: int, values: dict[str, Any], exc: ScenarioError) -> CampaignError:
        """The one line refusing sample ``k``: the dispersed paths and values the schema's error concerns."""
        msg = str(exc).removeprefix(": ")
        field = msg.split(":", 1)[0]
        blamed = [p for p in values if field.startswith(p) or p.startswith(field) or p in msg] or list(values)
        msg = msg.removeprefix("(top level): ")
        given = ", ".join(f"{p} = {values[p]!r}" for p in blamed)
        return CampaignError(f"{self.source}: sample {k} ({given}) is not a valid scenario: {msg}")


#: the top-level keys every sample sets itself (:meth:`Campaign._finish`)
_SAMPLE_KEYS = ("name", "seed", "description", "controllers", "plant", "paper_jperf", "paper_notes")


def _show(v: Any) -> str:
    """A dispersed value for a sentence: numbers to six digits (the file's fields hold them exactly)."""
    return f"{v:.6g}" if isinstance(v, float) else repr(v)


_DESIGNS: dict[str, list] = {}
#: the distributions whose values are floats: their column of the design is a float array (8 bytes a draw)
_NUMERIC = ("uniform", "normal", "lognormal")


def _design(c: Campaign, progress: Callable[[int], Any] | None = None) -> list:
    """Every draw's values as one column per dispersion (a float array, or a list for ``choice``,
    ``constant`` and ``follow``), computed once per process; ``progress(n)`` is told of every 10000 draws
    made (a campaign of millions takes minutes here)."""
    key = c.identity("")
    if key not in _DESIGNS:
        n, dists = c.spec.samples, list(c.spec.dispersions.values())
        u = np.empty((n, len(dists)))
        for r in range(n):
            u[r] = np.random.default_rng([c.spec.seed, r, 1]).random(len(dists))
            if progress is not None and ((r + 1) % 10_000 == 0 or r + 1 == n):
                progress((r % 10_000) + 1)
        if c.spec.sampling == "latin_hypercube":
            perm_rng = np.random.default_rng([c.spec.seed])
            for j in range(len(dists)):  # one draw per stratum of width 1/n in each dimension
                u[:, j] = (perm_rng.permutation(n) + u[:, j]) / n
        _DESIGNS[key] = [np.asarray(d.ppf(u[:, j]), float) if d.kind in _NUMERIC else d.ppf(u[:, j])
                         for j, d in enumerate(dists)]
    return _DESIGNS[key]


def _set_path(raw: dict, path: str, value: Any, source: str) -> None:
    """Set ``raw[a][b][0]...`` for ``a.b.0``: a missing mapping key is created, a list index must exist."""
    node: Any = raw
    parts = path.split(".")
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise CampaignError(f"{source}: {path}: the base scenario's {'.'.join(parts[:i]) or 'top level'} "
                                    f"has {len(node)} entries, no entry {part}")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise CampaignError(f"{source}: {path}: {'.'.join(parts[:i])} is a value, not a mapping or a list")


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file and its base scenario (not yet the samples).

    Parameters
    ----------
    path : str or Path
        The campaign file; its ``scenario`` is relative to it.

    Returns
    -------
    Campaign
        Its samples as scenarios: :meth:`Campaign.scenario`.

    Raises
    ------
    CampaignError, ScenarioError
        One line naming the file and the field.
    """
    path = Path(path)
    text, raw = read_yaml(path, CampaignError, "campaign")
    spec = validate_fields(CampaignSpec, raw, str(path), CampaignError, "campaign")
    scenario_path = Path(os.path.normpath(path.parent / spec.scenario))
    _, base = read_yaml(scenario_path)
    parse_scenario(base, str(scenario_path))  # the base must be a valid scenario by itself
    assert isinstance(base, dict)  # parse_scenario refuses anything else
    return Campaign(spec, base, str(path), str(scenario_path), text)


#: below this many samples validation is quick enough to need no progress bar
_QUIET_SAMPLES = 10_000


def validate_samples(c: Campaign, plant: str | None = None, progress: bool = False,
                     indices: Sequence[int] | None = None) -> set[str]:
    """Refuse the campaign if any of its samples (or of ``indices``) is not a valid scenario; returns the
    aircraft the samples' controllers model (what :func:`campaign_inputs` fingerprints). With
    ``progress``, a campaign of many samples shows the drawing and the validation as progress bars."""
    from harness.progress import progress_bar

    names: set[str] = set()
    todo = range(c.n_samples) if indices is None else list(indices)
    draw(c, progress)
    loud = progress and len(todo) >= _QUIET_SAMPLES
    bar = progress_bar(len(todo), f"{c.spec.name}: validating the samples") if loud else None
    try:
        if bar is not None:
            bar.unit = "sample"
        for i, k in enumerate(todo):
            sc = c.scenario(k, plant)
            names.add(sc.jsbsim_aircraft if (plant or sc.plant) == "jsbsim" else sc.aircraft)
            if bar is not None and ((i + 1) % 1000 == 0 or i + 1 == len(todo)):
                bar.update((i % 1000) + 1)
    finally:
        if bar is not None:
            bar.close()
    return names


def draw(c: Campaign, progress: bool = False) -> None:
    """Draw the campaign's dispersed values (:func:`_design`), with a progress bar for many samples."""
    from harness.progress import progress_bar

    if progress and c.spec.samples >= _QUIET_SAMPLES and c.identity("") not in _DESIGNS:
        with progress_bar(c.spec.samples, f"{c.spec.name}: drawing the samples") as bar:
            bar.unit = "sample"
            _design(c, bar.update)
    _design(c)


def probe_samples(c: Campaign, first: int) -> list[int]:
    """The samples validated before anything is written (the others are validated one batch at a time,
    as they fly): the first ``first``, the first of every grid cell, and per dispersion the samples of
    its smallest and largest value (or the first of each value a ``choice`` or ``constant`` gives). So a
    range that leaves the schema's bounds, and every aircraft the samples can fly, is seen up front."""
    draws = {0}
    for col in _design(c):
        if isinstance(col, np.ndarray):
            draws.update((int(np.argmin(col)), int(np.argmax(col))))
        else:
            seen: dict[str, int] = {}
            for r, v in enumerate(col):
                seen.setdefault(json.dumps(v, sort_keys=True, default=str), r)
            draws.update(seen.values())
    ks = set(range(min(first, c.n_samples)))
    ks.update(cell * c.spec.samples + r for cell in range(c.n_cells) for r in draws)
    return sorted(ks)


# ---------------------------------------------------------------- what the samples depend on

#: the packages whose source is the code a sample runs, and the libraries whose version changes its numbers
CODE_PACKAGES = ("aircraft_models", "controllers", "harness")
LIBRARIES = ("numpy", "scipy", "numba", "llvmlite", "jsbsim")


@functools.cache
def code_version() -> str:
    """sha256 of every source file of :data:`CODE_PACKAGES` and the versions of Python and
    :data:`LIBRARIES`: what the code of a sample is (a few milliseconds; a git commit would miss an
    uncommitted edit and an installed package has none)."""
    import platform
    from importlib import metadata

    h = hashlib.sha256(platform.python_version().encode())
    for lib in LIBRARIES:
        try:
            h.update(f"\0{lib}={metadata.version(lib)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"\0{lib}=none".encode())
    for pkg in CODE_PACKAGES:
        spec = importlib.util.find_spec(pkg)
        for root in (spec.submodule_search_locations or []) if spec else []:
            for f in sorted(Path(root).rglob("*.py")):
                if "__pycache__" not in f.parts:
                    h.update(f"\0{pkg}/{f.relative_to(root).as_posix()}\0".encode() + f.read_bytes())
    return h.hexdigest()


def _aircraft_file(name: str) -> Path | None:
    """The file :func:`aircraft_models.aircraft.load_aircraft` reads for ``name``: a path as given, else
    the shipped data, else the user's data directory (the same lookup)."""
    from aircraft_models.aircraft import DATA_DIR, user_data_dir

    if Path(name).suffix in (".yaml", ".yml"):
        return Path(name)
    for d in (DATA_DIR, user_data_dir()):
        if (d / f"{name}.yaml").is_file():
            return d / f"{name}.yaml"
    return None


def _digest(*paths: Path) -> str:
    """sha256 of the files' bytes; "missing" or "unreadable" says why there is none."""
    h = hashlib.sha256()
    for p in paths:
        try:
            h.update(p.read_bytes())
        except FileNotFoundError:
            return "missing"
        except OSError as exc:
            return f"unreadable ({exc.strerror or exc})"
    return h.hexdigest()


def campaign_inputs(c: Campaign, plant: str, aircraft: set[str]) -> dict[str, dict[str, str]]:
    """Everything outside the campaign and scenario files that enters its samples, each with the sha256
    of what it is now: ``{key: {"sha256": ..., "what": ...}}``. ``aircraft``: the models the samples'
    controllers fly (:func:`validate_samples`). Keys: ``code``; ``aircraft NAME`` (the data file, shipped
    or the user's in $HARNESS_DATA_DIR); ``jsbsim NAME`` (the JSBSim adapter's file); ``critic NAME`` (the
    SNAC critic artifact a critic controller would load, or "none")."""
    from aircraft_models.aircraft import AircraftDataError, load_aircraft
    from controllers.registry import uses_critic

    out = {"code": {"sha256": code_version(), "what": "the harness code (its source files or library versions)"}}
    critic = any(uses_critic(ctrl) for ctrl in c.controllers)
    for name in sorted(aircraft):
        path = _aircraft_file(name)
        out[f"aircraft {name}"] = {"sha256": _digest(path) if path else "missing",
                                   "what": f"the aircraft data {name} ({path or 'not found'})"}
        if plant != "jsbsim" and not critic:
            continue
        try:
            data = load_aircraft(name)
        except AircraftDataError:
            continue  # its samples fail to fly, saying why; the file's digest above covers a repaired file
        if plant == "jsbsim":
            from aircraft_models.jsbsim.settings import JSBSIM_DATA_DIR

            jpath = JSBSIM_DATA_DIR / f"{data.jsbsim_model or 'c172p'}.yaml"
            out[f"jsbsim {name}"] = {"sha256": _digest(jpath), "what": f"the JSBSim adapter's data ({jpath})"}
        if critic:
            from controllers.snac import artifact_key, critic_settings, search_dirs

            key = artifact_key(data, critic_settings(data))
            found = next((d / f"{key}.json" for d in search_dirs() if (d / f"{key}.json").is_file()), None)
            out[f"critic {name}"] = {"sha256": _digest(found, found.with_suffix(".npz")) if found else "none",
                                     "what": f"the SNAC critic for {name} ({found or 'none found'})"}
    return out


# ---------------------------------------------------------------- flying samples (runs in the workers)

Flyer = Callable[[Campaign, Sequence[int], str], list[dict]]


def _plain(v: Any) -> Any:
    """A value as plain data: numpy scalars unwrapped (a campaign file's values are YAML scalars)."""
    return v.item() if isinstance(v, np.generic) else v


def _py(v: Any) -> Any:
    """A plain value for a table cell: numpy scalars unwrapped, lists and mappings as JSON text."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, dict)):
        return json.dumps(v, sort_keys=True)
    return v


def _nan(v: float | None) -> float:
    return math.nan if v is None else float(v)


def _rows(c: Campaign, k: int, plant: str, outcome=None, reason: str = "", wall_s: float = math.nan) -> list[dict]:
    """One row per controller of sample ``k``: from its outcome, or all ``failed`` with ``reason``."""
    head = {"sample": k, "seed": c.sample_seed(k), **{p: _py(v) for p, v in c.values(k).items()}}
    if outcome is None:
        return [{**head, "controller": name, "plant": plant, "status": "failed", "reason": reason, "verdict": "fail",
                 "verdict_reason": "status failed", "jperf": math.nan, "j_normalised": math.nan, "t_end_s": 0.0,
                 "wall_s": wall_s}
                for name in c.controllers]
    rows = []
    for r in outcome.runs:
        row = {**head, "controller": r.controller, "plant": r.plant, "status": r.status, "reason": r.reason,
               "verdict": r.verdict, "verdict_reason": r.verdict_reason, "jperf": _py(r.info.get("jperf", math.nan)),
               "j_normalised": _py(r.info.get("j_normalised", math.nan)), "t_end_s": r.t_end}
        for key in ("final_U_error_fps", "final_theta_error_deg"):
            row[key] = _py(r.info.get(key, math.nan))
        m = r.metrics
        row.update(zip(_columns("metrics.", tuple(m), ""), [v if type(v) is float else _py(v) for v in m.values()]))
        judged = [(name, v) for name, v in r.criteria.items() if isinstance(v, dict) and "passed" in v]
        names = tuple(name for name, _ in judged)
        # None: not judged on this run (undetermined, waived, not defined in turbulence), not a failure
        row.update(zip(_columns("criteria.", names, ".passed"),
                       [None if v["passed"] is None else bool(v["passed"]) for _, v in judged]))
        # how far from failing, as a fraction of the limit (NaN: no continuous margin; verdicts.normalised_margin,
        # which has none where the criterion has no margin)
        row.update(zip(_columns("criteria.", names, ".margin_nd"),
                       [math.nan if v.get("margin") is None else _nan(normalised_margin(name, v))
                        for name, v in judged]))
        row["wall_s"] = wall_s
        rows.append(row)
    return rows


@functools.lru_cache(maxsize=64)
def _columns(prefix: str, names: tuple[str, ...], suffix: str) -> tuple[str, ...]:
    """The row keys of ``names`` (``metrics.NAME``, ``criteria.NAME.passed``): made once for the names a run has."""
    return tuple(f"{prefix}{n}{suffix}" for n in names)


def fly_samples(c: Campaign, indices: Sequence[int], plant: str) -> list[dict]:
    """Fly samples ``indices``; a sample that raises gives ``failed`` rows with the reason, so the others
    still fly. Pure in (campaign, indices, plant). Analytic samples fly as one batch when this process
    has cores to spare (in-process, one worker): each sample in its own thread, their compiled closed
    loops stepping together over the cores (:func:`harness.loop.fastloop.batched`, each row the same
    computation as the sample flown alone). A pool that already has a process per core flies them one
    after another (:func:`_worker_init`): threads would only contend for the interpreter."""
    if plant != "analytic" or len(indices) < 2:
        return _fly(c, indices, plant)
    from aircraft_models.jit import numba

    if numba.get_num_threads() < 2:
        return _fly(c, indices, plant)
    from harness.loop.fastloop import batched

    out: list[dict] = []
    indices = list(indices)
    shared: dict = {}  # one memo for the batch's threads (what one makes, the others take; a race makes it twice)
    for i in range(0, len(indices), ANALYTIC_BATCH):  # a thread a sample: a few dozen at a time
        out += [row for rows in batched(indices[i:i + ANALYTIC_BATCH], lambda k: _fly(c, [k], plant, shared))
                for row in rows]
    return out


def _worker_init(threads: int, c: Campaign | None = None, plant: str = "", parent: int = 0,
                 context: tuple[dict[str, str], str, list[str]] | None = None) -> None:
    """A pool worker's compiled batches use ``threads`` cores (its share), so workers x threads = cores.
    Given the campaign, the worker flies sample 0 for two steps: its first real sample then starts at
    full speed (kernels loaded from numba's cache, the critic read), while the parent is still busy.
    The worker dies with ``parent``, the campaign's process (:func:`_die_with_parent`). ``context``: the
    parent's environment, working directory and import path, for a worker forked from a forkserver (which
    has the server's, as they were when it started)."""
    if parent:
        _die_with_parent(parent)
    if context is not None:
        env, cwd, path = context
        os.environ.update(env)  # over the server's (what its imports set, e.g. JSBSIM_DEBUG, stays)
        os.chdir(cwd)
        sys.path[:] = path
    from aircraft_models.jit import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    if c is not None:
        from harness.run import run_scenario

        try:
            sc = c.scenario(0, plant)
            run_scenario(sc.model_copy(update={"duration_s": 2 * sc.dt_s}), plant)
        except Exception:  # noqa: BLE001  a warm-up only: the real flight reports what is wrong
            pass


#: prctl(2) option: the signal the kernel sends this process when the thread that forked it ends
PR_SET_PDEATHSIG = 1


def _die_with_parent(parent: int) -> None:
    """End this worker when process ``parent`` ends, however it ends (a SIGKILL runs no clean-up in it, and
    an orphan worker would fly on for minutes). On Linux the kernel sends SIGKILL (PR_SET_PDEATHSIG) to the
    campaign's own children; elsewhere, and in a forkserver's worker, a daemon thread polls the process tree
    twice a second. Either way a parent gone before this ran is caught by the first check of
    ``os.getppid()`` (an orphan is adopted by another process)."""
    armed = False
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            armed = ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False

    def die() -> None:  # at once, as the kernel would: nothing of the campaign is left to clean up here
        os.kill(os.getpid(), getattr(signal, "SIGKILL", signal.SIGTERM))

    def ours() -> bool:  # a forkserver's worker is the server's child, the server the campaign's
        up = os.getppid()
        return up == parent or _parent_of(up) == parent

    if not ours():
        die()
    # the kernel's signal serves a child of the campaign; not a forkserver's worker: the server outlives the
    # campaign while its workers live (each holds the server's liveness pipe, by multiprocessing's design)
    if armed and os.getppid() == parent:
        return

    def watch() -> None:
        while ours():
            time.sleep(0.5)
        die()

    threading.Thread(target=watch, name="harness-parent-watch", daemon=True).start()


def _parent_of(pid: int) -> int:
    """The parent of process ``pid`` (Linux: /proc), or 0 where it cannot be read."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return 0
    return int(stat.rsplit(")", 1)[1].split()[1])  # after the command name in parentheses: state, then ppid


#: the start of the reason of a sample that is not a valid scenario: ``run_campaign`` stops on it
INVALID = "not a valid scenario: "


def _fly(c: Campaign, indices: Sequence[int], plant: str, shared: dict | None = None) -> list[dict]:
    from harness.run import run_scenario

    out = []
    # what the batch's samples share (harness.run.prepare_scenario): the aircraft, the trims, what the commands give
    shared = {} if shared is None else shared
    for k in indices:
        t0 = time.perf_counter()
        try:
            sc = c.scenario(k, plant)  # the one validation of this sample (validate_samples checked a few)
        except CampaignError as exc:
            out += _rows(c, k, plant, reason=f"{INVALID}{exc}", wall_s=time.perf_counter() - t0)
            continue
        try:
            outcome = run_scenario(sc, plant, shared=shared)
            out += _rows(c, k, plant, outcome, wall_s=time.perf_counter() - t0)
        except Exception as exc:  # a trim that fails at a dispersed condition, a plant that cannot start...
            last = traceback.extract_tb(exc.__traceback__)[-1]
            why = f"{type(exc).__name__}: {exc} ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})"
            out += _rows(c, k, plant, reason=why, wall_s=time.perf_counter() - t0)
    return out


# ---------------------------------------------------------------- the output directory

def _read_marker(out: Path) -> dict | None:
    """The campaign marker of ``out``, None if there is none; refused if damaged."""
    marker = out / MARKER
    if not marker.exists():
        return None
    try:
        doc = json.loads(marker.read_bytes())
    except (OSError, ValueError) as exc:  # ValueError: a JSONDecodeError or a UnicodeDecodeError
        raise CampaignError(f"{out}: unreadable {MARKER} ({exc}); choose another --out") from None
    if not isinstance(doc, dict):
        raise CampaignError(f"{out}: {MARKER} is not a campaign marker; choose another --out")
    return doc


def prepare_out_dir(out: Path, c: Campaign, plant: str, inputs: dict[str, dict[str, str]] | None = None) -> None:
    """Claim ``out`` for this campaign: new or empty, or already ours for the same campaign and plant and
    the same ``inputs`` (:func:`campaign_inputs`; a resume with any of them changed is refused, naming it)."""
    from harness.report.output import write_atomic

    ident = c.identity(plant)
    if out.exists() and not out.is_dir():
        raise CampaignError(f"{out}: exists and is not a directory")
    doc = _read_marker(out)
    if doc is not None:
        if doc.get("identity") != ident:
            raise CampaignError(f"{out}: holds campaign {doc.get('campaign')!r} on plant {doc.get('plant')!r} "
                                f"with other "
                                "settings (its samples would not match this campaign); choose another --out")
        if inputs is not None:
            _check_inputs(out, doc.get("inputs"), inputs)
        return
    if out.exists() and any(out.iterdir()):
        raise CampaignError(f"{out}: exists, is not empty and was not written by `harness campaign`; "
                            "choose another --out")
    doc = {"tool": "harness campaign", "campaign": c.spec.name, "plant": plant, "identity": ident,
           "inputs": inputs or {}}
    write_atomic(out / MARKER, (json.dumps(doc, indent=1) + "\n").encode())


def _check_inputs(out: Path, old: Any, new: dict[str, dict[str, str]]) -> None:
    """Refuse a resume whose inputs are not those the directory's samples were flown with."""
    again = f"its samples would mix two versions; rerun with another --out (or remove {out} to start over)"
    if not isinstance(old, dict) or not all(isinstance(v, dict) for v in old.values()):
        raise CampaignError(f"{out}: resume refused: written by an earlier harness that did not record the "
                            f"inputs of its samples (aircraft data, critics, code); rerun with another --out")
    def digest(d: dict, k: str) -> Any:
        return (d.get(k) or {}).get("sha256")

    changed = [k for k in sorted(set(old) | set(new)) if digest(old, k) != digest(new, k)]
    if changed:
        what = "; ".join((new.get(k) or old.get(k) or {}).get("what", k) for k in changed)
        raise CampaignError(f"{out}: resume refused: changed since its first samples were flown: {what}; {again}")


def finished(out: Path, c: Campaign) -> set[int]:
    """Samples whose rows are on disk, complete (:func:`holdings`)."""
    return set(holdings(out, c))


def holdings(out: Path, c: Campaign, written: Written | None = None) -> dict[int, str]:
    """Sample -> the part file (``DIR/parts/*.parquet``, :func:`_write_part`) holding its rows complete:
    one row per controller of the campaign. A part that cannot be read (damaged) holds nothing, and a
    sample with rows missing is not complete: either is flown again. A sample in two parts (flown again
    after a part lost some of its rows) is taken from the first, in name order. ``written``: the parts this
    process wrote (:class:`Written`), read from memory while the file is still the one written."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    held: dict[int, str] = {}
    d = out / PARTS
    if not d.is_dir():
        return held
    want = sorted(c.controllers)
    for p in sorted(d.glob("*.parquet")):
        t = written.get(p) if written is not None else None
        if t is None:
            try:
                t = pq.read_table(p, columns=["sample", "controller"])
            except (OSError, ValueError, KeyError, pa.ArrowException):
                continue
        got: dict[int, list[str]] = {}
        for k, ctrl in zip(t.column("sample").to_pylist(), t.column("controller").to_pylist()):
            got.setdefault(k, []).append(str(ctrl))
        for k, ctrls in got.items():
            if isinstance(k, int) and 0 <= k < c.n_samples and k not in held and sorted(ctrls) == want:
                held[k] = p.name
    return held


class Written:
    """The part files this process wrote, kept in memory (up to :data:`WRITTEN_ROWS` rows) so that the results
    table is made without reading them back. A part is taken from here only while its file is the one
    written (its size and modification time): one replaced or damaged since is read from disk, as any other."""

    def __init__(self, limit: int | None = None) -> None:
        self.limit = WRITTEN_ROWS if limit is None else limit
        self.rows = 0
        self._tables: dict[str, tuple[Any, int, int]] = {}

    def add(self, path: Path, table) -> None:
        """Keep ``table``, just written to ``path``, if the limit allows."""
        if self.rows + table.num_rows > self.limit:
            return
        try:
            st = path.stat()
        except OSError:
            return
        self._tables[path.name] = (table, st.st_size, st.st_mtime_ns)
        self.rows += table.num_rows

    def get(self, path: Path):
        """The table written to ``path``, or None when it was not kept or the file changed since."""
        kept = self._tables.get(path.name)
        if kept is None:
            return None
        try:
            st = path.stat()
        except OSError:
            return None
        return kept[0] if (st.st_size, st.st_mtime_ns) == kept[1:] else None


#: rows of part files kept in memory for the results table (:class:`Written`): 40 000 rows of ~140 columns,
#: some 50 MB; a larger campaign reads the rest back
WRITTEN_ROWS = 40_000


def _part_name(batch: Sequence[int]) -> str:
    """The part file of a batch: its first sample, its size and a digest of its samples (a batch flown
    again after its part was damaged replaces that part; any other batch has a name of its own)."""
    digest = hashlib.sha256(",".join(map(str, batch)).encode()).hexdigest()[:10]
    return f"{batch[0]:07d}-{len(batch)}-{digest}.parquet"


def _table(rows: list[dict]):
    """A batch's rows as one Arrow table, a column per key any row has, in the order they first appear (null
    where a row has none: a sample that failed to fly has no metrics). Converted in one call, as a struct per
    row (each column's type inferred as for a list of its values): a third faster than a list a column."""
    import pyarrow as pa

    return pa.Table.from_struct_array(pa.array(rows)) if rows else pa.table({})


def _write_part(parts_fd: int, batch: Sequence[int], rows: list[dict]):
    """A batch's rows as one Parquet file, through a temporary file and a rename, so a killed campaign leaves
    whole files or none. Without the fsync of results.write_atomic: after a power cut, rerunning re-flies
    what the disk lost, while the atomic rename still never exposes a half-written file. Both calls are
    relative to ``parts_fd``, the open parts directory. Returns the table written."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    buf = pa.BufferOutputStream()
    table = _table(rows)
    # plain pages, statistics of the sample column only: half the time of the defaults, a part is read once
    pq.write_table(table, buf, compression="none", use_dictionary=False, write_statistics=["sample"])
    name = _part_name(batch)
    tmp = f".{name}.{os.getpid()}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644, dir_fd=parts_fd)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(buf.getvalue().to_pybytes())
        os.replace(tmp, name, src_dir_fd=parts_fd, dst_dir_fd=parts_fd)
    except BaseException:
        try:
            os.unlink(tmp, dir_fd=parts_fd)
        except FileNotFoundError:
            pass
        raise
    return table


#: samples per window when the results table is written: its memory, whatever the campaign's size
RESULT_WINDOW = 20_000


def _is_passed(col: str) -> bool:
    return col.startswith("criteria.") and col.endswith(".passed")


def _bools(df):
    """criteria.*.passed as pandas' nullable boolean (None: not judged on that run)."""
    for col in df.columns:
        if _is_passed(col):
            df[col] = df[col].astype("boolean")
    return df


def write_results(out: Path, c: Campaign, dest: Path | None = None, written: Written | None = None) -> Path:
    """Write the results table (``results.parquet``, one row per sample and controller, in order) from the
    part files, :data:`RESULT_WINDOW` samples at a time (memory bounded whatever the samples), through a
    temporary file and a rename; ``written``: the parts this process wrote, taken from memory where they are
    unchanged on disk (:class:`Written`). Raises CampaignError when a sample's rows are missing."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    dest = dest or out / "results.parquet"
    held = holdings(out, c, written)
    missing = next((k for k in range(c.n_samples) if k not in held), None)
    if missing is not None:  # gone or damaged since it was counted done: never a table with rows missing
        raise CampaignError(f"{out / PARTS}: sample {missing} missing or incomplete (changed by another process "
                            "while the campaign ran?); rerun the same command to fly it again")
    d = out / PARTS
    files = sorted(set(held.values()))
    def read(f: str, schema: bool = False):
        t = written.get(d / f) if written is not None else None
        if t is not None:
            return t.schema if schema else t
        return pq.read_schema(d / f) if schema else pq.read_table(d / f)

    schema = pa.unify_schemas([read(f, True) for f in sorted(files, key=lambda f: int(f.split("-")[0]))],
                              promote_options="permissive")
    schema = pa.schema([f.with_type(pa.bool_()) if _is_passed(f.name) and pa.types.is_null(f.type) else f
                        for f in schema])  # a criterion judged on no run yet: still a boolean column
    windows: dict[int, dict[str, list[int]]] = {}
    for k, f in held.items():
        windows.setdefault(k // RESULT_WINDOW, {}).setdefault(f, []).append(k)
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
    writer = None
    try:
        for w in sorted(windows):
            parts = []
            for f, ks in windows[w].items():
                t = read(f)
                parts.append(_conform(t.filter(pc.is_in(t.column("sample"), value_set=pa.array(ks))), schema))
            table = pa.concat_tables(parts).sort_by([("sample", "ascending"), ("controller", "ascending")])
            if writer is None:  # pandas' metadata from one row (criteria.*.passed: nullable boolean), then Arrow only
                head = pa.Table.from_pandas(_bools(table.slice(0, 1).to_pandas()), schema=schema, preserve_index=False)
                writer = pq.ParquetWriter(tmp, head.schema)
            writer.write_table(_conform(table, writer.schema))
        if writer is not None:
            writer.close()
            writer = None
        os.replace(tmp, dest)
    finally:
        if writer is not None:
            writer.close()
        tmp.unlink(missing_ok=True)
    return dest


def _conform(t, schema):
    """Table ``t`` with the columns of ``schema``, in its order and types (null where ``t`` has none)."""
    import pyarrow as pa

    have = {f.name: i for i, f in enumerate(t.schema)}
    cols = [(t.column(have[f.name]) if t.schema.field(have[f.name]).type == f.type else
             t.column(have[f.name]).cast(f.type)) if f.name in have else pa.nulls(len(t), f.type) for f in schema]
    return pa.Table.from_arrays(cols, schema=schema)


def load_results(path: str | Path):
    """The results table of a campaign directory (or its ``results.parquet``) as pandas, as the report
    takes it."""
    import pandas as pd

    path = Path(path)
    return _bools(pd.read_parquet(path / "results.parquet" if path.is_dir() else path))


def collect(out: Path, c: Campaign, written: Written | None = None):
    """The results table from the part files (:func:`write_results`; ``written``: those this process wrote):
    one row per sample and controller, in order."""
    return load_results(write_results(out, c, written=written))


# ---------------------------------------------------------------- executors

# Each executor flies "batches" (tuples of sample indices; one sample each unless run_campaign is given
# batch > 1 for a core that flies many samples at once) and hands each batch's rows to on_rows.
DIED = "the worker process died flying this sample (killed or crashed)"
#: --workers above this many per core is refused: more processes only contend for the cores, and a
#: mistyped count (--workers 10000) would fork until the system refuses
MAX_WORKERS_PER_CORE = 4
#: seconds a dask scheduler has to accept the connection and answer, so an address that never replies ends
CONNECT_TIMEOUT_S = 10.0
DASK_EXTRA = "pip install 'snac-ndi-harness[dask]'"


def check_workers(workers: int | None) -> int:
    """``workers`` (default: the cores), refused when negative or above :data:`MAX_WORKERS_PER_CORE` x cores."""
    cores = os.cpu_count() or 1
    if workers is None:
        return cores
    if workers < 0:
        raise CampaignError(f"--workers {workers}: must be 0 or more")
    if workers > MAX_WORKERS_PER_CORE * cores:
        raise CampaignError(f"--workers {workers}: more than {MAX_WORKERS_PER_CORE} x the {cores} cores of this "
                            f"machine ({MAX_WORKERS_PER_CORE * cores}); more workers than cores only contend for them")
    return workers


def _in_process(c, batches, plant, on_rows, flyer) -> None:
    for b in batches:
        on_rows(b, flyer(c, list(b), plant))


def _cannot_start(workers: int, exc: OSError) -> CampaignError:
    return CampaignError(f"cannot start {workers} worker processes: {exc.strerror or exc}; ask for fewer with "
                         "--workers (the finished samples are kept)")


#: what a forkserver imports before it forks the workers (:func:`_start_method`): what they fly with
FORKSERVER_PRELOAD = ("harness.campaign.runner", "harness.run")


def _new_pool(workers: int, c: Campaign | None = None, plant: str = ""):
    """A pool of ``workers`` processes, each with its share of the cores and dying with this process;
    given the campaign, its processes start now (importing the harness, loading the compiled kernels and
    the critic by flying sample 0 for two steps) while this process goes on, e.g. validating the samples."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    threads = max(1, (os.cpu_count() or 1) // workers)
    method = _start_method()
    ctx = multiprocessing.get_context(method)
    # a forkserver's workers are forked from a server started once a process, with the harness imported: they
    # take this process's environment, working directory and import path as a spawned worker would
    context = None
    if method == "forkserver":
        ctx.set_forkserver_preload(list(FORKSERVER_PRELOAD))  # no effect once the server runs
        context = (dict(os.environ), os.getcwd(), list(sys.path))
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                             initargs=(threads, c, plant, os.getpid(), context))
    if c is not None:
        try:
            for _ in range(workers):  # a process is spawned per submitted task, up to max_workers
                ex.submit(int)
        except OSError as exc:  # fork refused (EAGAIN: the process limit)
            ex.shutdown(wait=False, cancel_futures=True)
            raise _cannot_start(workers, exc) from None
    return ex


def _start_method() -> str:
    """``fork`` where it is safe and available: one thread in this process and numba's thread pool not
    started (a forked worker has the harness imported: about a second less per worker than a spawned one,
    which imports it again). Else, on Linux, ``forkserver`` (a process with threads: a notebook's kernel, a
    GUI, pytest-xdist's workers): a server process, single-threaded, started once with the harness imported
    (:data:`FORKSERVER_PRELOAD`), forks each worker, as cheap as ``fork`` after the first and as safe as
    ``spawn``; its workers watch for this process's end (:func:`_die_with_parent`). Else ``spawn``."""
    import multiprocessing

    methods = multiprocessing.get_all_start_methods()
    fallback = "forkserver" if "forkserver" in methods and sys.platform.startswith("linux") else "spawn"
    if "fork" not in methods or threading.active_count() > 1:
        return fallback
    try:
        from numba.np.ufunc import parallel
    except ImportError:
        return fallback
    return fallback if getattr(parallel, "_is_initialized", True) else "fork"


def _process_pool(c, batches, plant, workers, on_rows, flyer, first=None, keep=False):
    """A process pool (``first``: one already started by :func:`_new_pool`). At most two
    batches per worker are in flight, so when a worker dies (the pool breaks) only those few are
    suspects: each of their samples is flown again alone, and one that kills its worker again is
    recorded failed. The rest go on in a new pool. With ``keep``, the pool that flew the last batches is
    returned open when it is intact (for the next call, :class:`Executor`); else None."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    pending: deque = deque()  # batches taken from ``batches`` (an iterable, read as the pool needs them)
    source = iter(batches)

    def more() -> bool:
        if not pending:
            b = next(source, None)
            if b is not None:
                pending.append(b)
        return bool(pending)

    kept = None
    while more():
        suspects: list[int] = []
        ex, first = first or _new_pool(workers), None
        inflight: dict = {}
        intact = False
        try:
            while more() or inflight:
                try:
                    while len(inflight) < 2 * workers and more():
                        inflight[ex.submit(flyer, c, list(pending[0]), plant)] = pending[0]
                        pending.popleft()
                except BrokenProcessPool:  # broke since the last wait: its futures in flight say so below
                    if not inflight:
                        break
                except OSError as exc:  # a process could not be started (EAGAIN)
                    raise _cannot_start(workers, exc) from None
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for f in done:
                    b = inflight.pop(f)
                    try:
                        on_rows(b, f.result())
                    except BrokenProcessPool:
                        suspects += b
                if suspects:
                    suspects += [k for b in inflight.values() for k in b]
                    break
            intact = not suspects and not more()
        finally:
            if keep and intact:
                kept = ex
            else:
                ex.shutdown(wait=True, cancel_futures=True)
        alone = None
        try:
            for k in sorted(suspects):  # one at a time in a one-worker pool, replaced when it breaks
                alone = alone or _new_pool(1)
                try:
                    rows = alone.submit(flyer, c, [k], plant).result()
                except BrokenProcessPool:
                    rows = _rows(c, k, plant, reason=DIED)
                    alone.shutdown(wait=True)
                    alone = None
                except OSError as exc:
                    raise _cannot_start(1, exc) from None
                on_rows((k,), rows)
        finally:
            if alone is not None:
                alone.shutdown(wait=True, cancel_futures=True)
    if kept is None and first is not None and keep:  # nothing to fly: the pool handed in is still the one to keep
        kept = first
    return kept


def _require_dask(scheduler: str) -> None:
    """Refuse ``--scheduler`` in one line, before anything is written, when dask.distributed is missing."""
    try:
        import dask.distributed  # noqa: F401
        import distributed  # noqa: F401
    except ImportError as exc:
        raise CampaignError(f"--scheduler {scheduler}: needs dask.distributed, which is not installed ({exc}); "
                            f"install the [dask] extra: {DASK_EXTRA}") from None


def _short(exc: BaseException, limit: int = 200) -> str:
    text = " ".join(str(exc).split()) or "no answer"
    return text if len(text) <= limit else text[:limit] + "..."


def _probe(address: str) -> None:
    """Connect to ``address`` and read the dask handshake within :data:`CONNECT_TIMEOUT_S`, or raise.
    distributed's own ``connect`` bounds the TCP connection but then awaits the handshake without a bound,
    so a server that accepts and never replies would hang ``Client`` for ever. Run in a thread of its own
    (an event loop of its own, whatever the caller's) and cancelled at the timeout."""
    import asyncio

    from distributed.comm import connect

    async def probe() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=CONNECT_TIMEOUT_S), CONNECT_TIMEOUT_S)
        await comm.close()

    failed: list[BaseException] = []

    def run() -> None:
        try:
            asyncio.run(probe())
        except BaseException as exc:  # noqa: BLE001  handed to the caller
            failed.append(exc)

    t = threading.Thread(target=run, name="harness-dask-probe", daemon=True)
    t.start()
    t.join(CONNECT_TIMEOUT_S + 5.0)  # the cancellation itself should never hang; if it does, do not wait on it
    if t.is_alive():
        raise TimeoutError("no answer")
    if failed:
        raise failed[0]


def _dask_connect(scheduler: str, workers: int):
    """(client, cluster): a client of the scheduler at ``scheduler``, or of a new LocalCluster of ``workers``
    processes on 127.0.0.1 for "local" (cluster None for a remote scheduler). An address that does not
    answer within :data:`CONNECT_TIMEOUT_S`, or answers with something that is not dask (its bytes read
    as a frame length: "Unable to allocate 3.07 EiB"), is refused in one line."""
    import logging

    import dask
    from dask.distributed import Client, LocalCluster

    cluster = None
    log = logging.getLogger("distributed")  # its own lines about a failed connection would follow ours
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        with dask.config.set({"distributed.comm.timeouts.connect": f"{CONNECT_TIMEOUT_S}s"}):
            if scheduler == "local":
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
                return Client(cluster, timeout=CONNECT_TIMEOUT_S), cluster
            _probe(scheduler)
            return Client(scheduler, timeout=CONNECT_TIMEOUT_S), None
    except Exception as exc:  # noqa: BLE001  OSError, TimeoutError, ValueError, MemoryError, CommClosedError...
        if cluster is not None:
            cluster.close()
        what = "cannot start a local dask cluster" if scheduler == "local" else \
            f"no dask scheduler answered there within {CONNECT_TIMEOUT_S:g} s"
        raise CampaignError(f"--scheduler {scheduler}: {what} ({type(exc).__name__}: {_short(exc)})") from None
    finally:
        log.setLevel(level)


def _local_threads(scheduler: str | None, workers: int) -> int | None:
    """numba's threads per task on a LocalCluster of ``workers`` processes: its share of this machine's cores
    (a remote worker keeps its own NUMBA_NUM_THREADS: docs/cluster.md)."""
    return max(1, (os.cpu_count() or 1) // max(1, workers)) if scheduler == "local" else None


def _dask_close(client, cluster) -> None:
    client.close()
    if cluster is not None:
        cluster.close()


#: dask tasks (batches) in flight per worker: enough to keep a worker busy while its last result travels
DASK_INFLIGHT = 4


def _dask_task(flyer: Flyer, c: Campaign, indices: list[int], plant: str, threads: int | None) -> list[dict]:
    """One dask task: ``flyer`` on a batch, its compiled batches on ``threads`` cores (numba's count is the
    calling thread's, so it is set in the task's own thread; None leaves the worker's NUMBA_NUM_THREADS)."""
    if threads:
        from aircraft_models.jit import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    return flyer(c, indices, plant)


def _dask_warm(client, c: Campaign, plant: str) -> None:
    """Every worker flies sample 0 for two steps (:func:`_worker_init`), as a pool's processes do as they start:
    the kernels loaded and the critic read before the campaign's clock starts."""
    client.run(_worker_init, 1, c, plant)


def _dask(client, c, batches, plant, on_rows, flyer, workers: int = 1, threads: int | None = None) -> str:
    """Fly ``batches`` (an iterable, read as tasks are submitted) on the dask cluster, a task a batch, at most
    :data:`DASK_INFLIGHT` per worker in flight (so the client holds few futures whatever the samples);
    ``threads``: numba's threads per task (:func:`_dask_task`)."""
    from dask.distributed import as_completed

    address = client.scheduler.address
    tag = c.identity(plant)[:12]
    remote = client.scatter(c, broadcast=True)  # the campaign travels once per worker, not once a task
    source = iter(batches)
    futures: dict = {}

    def submit() -> bool:
        b = next(source, None)
        if b is None:
            return False
        futures[client.submit(_dask_task, flyer, remote, list(b), plant, threads,
                              key=f"harness-campaign-{tag}-{b[0]}-{len(b)}")] = b
        return True

    limit = DASK_INFLIGHT * max(1, workers)
    while len(futures) < limit and submit():
        pass
    queue = as_completed(list(futures))
    for f in queue:
        b = futures.pop(f)
        if submit():
            queue.add(next(reversed(futures)))
        try:
            rows = f.result()
        except Exception as exc:  # KilledWorker: the batch took down its worker(s)
            rows = [r for k in b for r in _rows(c, k, plant, reason=f"{type(exc).__name__}: {exc}")]
        on_rows(b, rows)
        f.release()
    return address


class Executor:
    """One executor kept open for many calls, each flying samples of a campaign: what a search that flies its
    candidates generation by generation needs (a pool started once, one dask client). The same executors as
    :func:`run_campaign`'s: this process (``workers=0``), a local process pool (``workers`` processes, default
    the cores) or a dask cluster (``scheduler``: ``tcp://host:port`` or ``local``).

    ``warm``: a campaign whose sample 0 the pool's processes fly for two steps as they start
    (:func:`_worker_init`). Use as a context manager; :meth:`fly` returns the rows by sample."""

    def __init__(self, plant: str, workers: int | None = None, scheduler: str | None = None,
                 warm: Campaign | None = None, flyer: Flyer = fly_samples) -> None:
        self.plant, self.flyer, self.scheduler = plant, flyer, scheduler
        self.workers = check_workers(workers)
        self._pool, self._client, self._cluster = None, None, None
        self._threads = _local_threads(scheduler, self.workers)
        if scheduler:
            _require_dask(scheduler)
            self._client, self._cluster = _dask_connect(scheduler, self.workers or (os.cpu_count() or 1))
        elif self.workers:
            self._pool = _new_pool(self.workers, warm, plant)

    @property
    def parallel(self) -> int:
        """How many samples fly at once (the pool's processes; a dask cluster's workers when it has any)."""
        if self._client is not None:
            return max(1, len(self._client.scheduler_info().get("workers", {})) or self.workers or 1)
        return max(1, self.workers)

    def describe(self) -> dict[str, Any]:
        """What flew the samples, as ``campaign.json`` records it."""
        if self._client is not None:
            return {"kind": "dask.distributed", "scheduler": self.scheduler, "address": self._client.scheduler.address}
        return {"kind": "process pool", "workers": self.workers} if self.workers else {"kind": "in-process"}

    def fly(self, c: Campaign, indices: Sequence[int]) -> dict[int, list[dict]]:
        """Fly samples ``indices`` of ``c`` (spread over the executor's processes); the rows of each sample."""
        indices = list(indices)
        if not indices:
            return {}
        per = max(1, -(-len(indices) // self.parallel))
        batches = [tuple(indices[i:i + per]) for i in range(0, len(indices), per)]
        got: dict[int, list[dict]] = {}

        def on_rows(batch: tuple[int, ...], rows: list[dict]) -> None:
            for k in batch:
                got[k] = [r for r in rows if r["sample"] == k] or _rows(
                    c, k, self.plant, reason="the flyer returned no rows for this sample")

        if self._client is not None:
            _dask(self._client, c, batches, self.plant, on_rows, self.flyer, self.parallel, self._threads)
        elif self.workers == 0:
            _in_process(c, batches, self.plant, on_rows, self.flyer)
        else:
            self._pool = _process_pool(c, batches, self.plant, self.workers, on_rows, self.flyer, self._pool,
                                       keep=True)
        return {k: got[k] for k in indices}

    def close(self) -> None:
        """Shut the pool down, or close the dask client (and the local cluster it started)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            _dask_close(self._client, self._cluster)
            self._client = self._cluster = None

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: analytic samples per batch by default: enough to keep a batch's compiled flights stepping together in one
#: process, few enough that the pool's last batches end together (1000 samples, 2 workers: 8.7 s, 9.2 s at 50)
ANALYTIC_BATCH = 20
#: at most this many samples a batch by default: a campaign of many samples flies in batches of up to this
#: (a part file and a task each; their cost spread over more samples), still many per worker
MAX_BATCH = 500
#: batches per worker a large campaign is cut into at least, so the last ones end together
BATCHES_PER_WORKER = 16


def _batch_size(batch: int | None, todo: int, workers: int, plant: str) -> int:
    if batch is not None:
        return max(1, batch)
    per = max(1, -(-todo // max(1, workers)))
    if plant != "analytic":
        return 1
    return min(per, max(ANALYTIC_BATCH, min(MAX_BATCH, todo // (BATCHES_PER_WORKER * max(1, workers)))))


def _span(batch: Sequence[int]) -> str:
    return f"sample {batch[0]}" if len(batch) == 1 else f"samples {batch[0]}-{batch[-1]}"


def _chunks(todo: Iterable[int], size: int) -> Iterator[tuple[int, ...]]:
    """``todo`` cut into tuples of ``size`` (the last shorter), lazily."""
    it = iter(todo)
    while chunk := tuple(itertools.islice(it, size)):
        yield chunk


def run_campaign(path: str | Path, out_dir: str | Path, *, plant: str | None = None, workers: int | None = None,
                 scheduler: str | None = None, progress: bool = True, flyer: Flyer = fly_samples,
                 batch: int | None = None, report: bool = True):
    """Fly every missing sample of the campaign at ``path`` into ``out_dir`` and write the results table,
    ``campaign.json`` and the report; returns the table (pandas), one row per sample and controller.

    ``workers``: processes of the local pool (default all cores; 0 flies in this process; at most
    :data:`MAX_WORKERS_PER_CORE` per core, and never more than there are batches to fly), or of the
    LocalCluster with ``scheduler="local"``; ``scheduler="tcp://host:port"`` uses that dask cluster.
    ``flyer(campaign, indices, plant) -> rows`` flies the samples (default :func:`fly_samples`); each call
    gets up to ``batch`` samples, so a core that flies many samples at once drops in here. The default
    ``batch`` is 1 on JSBSim and, on the analytic plant, enough samples per worker to keep the compiled
    batches long (:data:`ANALYTIC_BATCH`, fewer when there are fewer samples).

    Nothing is written before the campaign, a probe of its samples (:func:`probe_samples`; every other
    sample is validated where it flies, and an invalid one stops the campaign, the batches before it kept),
    the output directory and (with ``scheduler``) the connection to dask have been checked.

    Parameters
    ----------
    path : str or Path
        The campaign file.
    out_dir : str or Path
        The campaign directory: new, empty, or one this campaign (same definition, base scenario, plant) wrote,
        which is resumed if its samples' inputs (aircraft data, critics, code) are unchanged; anything else
        raises CampaignError.
    plant : str, optional
        ``"analytic"`` or ``"jsbsim"``; default the base scenario's.
    progress : bool
        Show a progress bar on stderr.
    report : bool
        Write ``report.html``, ``report.md`` and the figures (imports matplotlib).

    Returns
    -------
    pandas.DataFrame
        One row per sample and controller, in order (:func:`collect`); also in ``out_dir/results.parquet``.
    """
    started = time.time()
    c = load_campaign(path)
    plant = plant or c.base.get("plant", "analytic")
    workers, cores = check_workers(workers), os.cpu_count() or 1
    if scheduler:
        _require_dask(scheduler)
    out = Path(out_dir)
    # what is left to fly sizes the pool: read only here, the directory is claimed after the validation
    left = c.n_samples - (len(finished(out, c)) if (out / MARKER).is_file() else 0)
    batch = _batch_size(batch, left, workers, plant)
    n_workers = min(workers, -(-left // batch))  # no more processes than batches to fly
    pool = _new_pool(n_workers, c, plant) if n_workers and not scheduler and flyer is fly_samples else None
    parts_fd, bar, client, cluster = None, None, None, None
    try:  # from here on the pool, the dask client, the parts directory and the progress bar are released
        # a few samples up front (the first batch, each grid cell, each dispersion's extremes); every other
        # sample is validated where it flies, one batch at a time, and stops the campaign if it is invalid
        draw(c, progress)
        aircraft = validate_samples(c, plant, progress, probe_samples(c, batch))
        inputs = campaign_inputs(c, plant, aircraft)
        if scheduler and left:  # before anything is written: an unreachable scheduler leaves nothing behind
            client, cluster = _dask_connect(scheduler, min(workers or cores, -(-left // batch)))
        prepare_out_dir(out, c, plant, inputs)
        held = holdings(out, c)
        n_done, n_todo = len(held), c.n_samples - len(held)
        batches = _chunks((k for k in range(c.n_samples) if k not in held), batch)
        if scheduler and n_todo and client is None:  # samples lost since they were counted above
            client, cluster = _dask_connect(scheduler, min(workers or cores, -(-n_todo // batch)))
        if client is not None and n_todo and flyer is fly_samples:
            _dask_warm(client, c, plant)
        (out / PARTS).mkdir(exist_ok=True)
        parts_fd = os.open(out / PARTS, os.O_RDONLY | os.O_DIRECTORY)
        from tqdm import tqdm

        bar = tqdm(total=c.n_samples, initial=n_done, desc=f"{c.spec.name} ({plant})", unit="sample",
                   disable=not progress, file=sys.stderr, mininterval=0.5 if sys.stderr.isatty() else 5.0,
                   smoothing=0.1, dynamic_ncols=True)
        failed_now = flown_now = 0
        written = Written()

        def on_rows(batch: tuple[int, ...], rows: list[dict]) -> None:
            nonlocal failed_now, flown_now
            by_sample: dict[int, list[dict]] = {k: [] for k in batch}
            for r in rows:
                by_sample.setdefault(r["sample"], []).append(r)
            got = []
            for k in batch:
                mine = by_sample[k] or _rows(c, k, plant, reason="the flyer returned no rows for this sample")
                invalid = next((str(r["reason"]) for r in mine if str(r["reason"]).startswith(INVALID)), None)
                if invalid is not None:  # refused as validate_samples would have: the batches before it are kept
                    n = n_done + flown_now
                    raise CampaignError(f"{invalid.removeprefix(INVALID)} ({n} finished sample"
                                        f"{' is' if n == 1 else 's are'} kept in {out / PARTS}/)")
                failed_now += any(r["status"] == "failed" for r in mine)
                got += mine
            try:
                table = _write_part(parts_fd, batch, got)
                if table is not None:  # kept for the results table (a stand-in for _write_part may return none)
                    written.add(out / PARTS / _part_name(batch), table)
            except OSError as exc:  # a full disk: the batches written so far stay, complete
                n = n_done + flown_now
                raise CampaignError(f"{out / PARTS}: cannot write {_span(batch)}: "
                                    f"{exc.strerror or exc}; {n} finished sample{' is' if n == 1 else 's are'} "
                                    "kept there, rerun the same command to fly the rest") from None
            flown_now += len(batch)
            bar.update(len(batch))

        t0 = time.perf_counter()
        executor: dict[str, Any]
        if scheduler:
            n_dask = min(workers or cores, -(-n_todo // batch))
            address = _dask(client, c, batches, plant, on_rows, flyer, n_dask, _local_threads(scheduler, n_dask)) \
                if n_todo else scheduler
            executor = {"kind": "dask.distributed", "scheduler": scheduler, "address": address}
        elif workers == 0:
            _in_process(c, batches, plant, on_rows, flyer)
            executor = {"kind": "in-process"}
        else:
            if n_todo:
                _process_pool(c, batches, plant, min(workers, -(-n_todo // batch)), on_rows, flyer, pool)
                pool = None
            executor = {"kind": "process pool", "workers": workers}
    finally:
        if bar is not None:
            bar.close()
        if parts_fd is not None:
            os.close(parts_fd)
        if pool is not None:  # refused, nothing left to fly, or interrupted before it flew
            pool.shutdown(wait=False, cancel_futures=True)
        if client is not None:
            _dask_close(client, cluster)
    wall = time.perf_counter() - t0
    try:
        df = collect(out, c, written)
        _write_outputs(out, c, df, plant, {
            "executor": executor, "inputs": inputs, "batch": batch,
            "timing": {"started_utc": datetime.fromtimestamp(started, UTC).isoformat(timespec="seconds"),
                       "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"),
                       "flying_wall_s": wall, "samples_flown_now": n_todo, "samples_already_done": n_done,
                       "samples_failed_now": failed_now},
        }, report)
    except OSError as exc:  # each file is replaced whole or not at all: nothing earlier is lost
        raise CampaignError(f"{out}: cannot write the results: {exc.strerror or exc}; every sample is kept in "
                            f"{out / PARTS}, rerun the same command to write them") from None
    return df


def _write_outputs(out: Path, c: Campaign, df, plant: str, run_info: dict, report: bool) -> None:
    """``campaign.json`` and the report, beside the results table (:func:`write_results`)."""
    from harness.provenance import versions
    from harness.report.output import write_atomic

    doc = {"campaign": c.spec.name, "file": c.source, "file_sha256": hashlib.sha256(c.text.encode()).hexdigest(),
           "identity": c.identity(plant), "plant": plant, "samples": c.n_samples, "rows": len(df),
           "campaign_text": c.text, "definition": c.spec.model_dump(mode="json", exclude_unset=True),
           "base_scenario": c.scenario_path,
           **run_info, "versions": versions()}
    write_atomic(out / "campaign.json", (json.dumps(doc, indent=2, default=str) + "\n").encode())
    if report:
        from harness.campaign.report import write_report

        write_report(out, c, df, plant)


# ---------------------------------------------------------------- export and CLI

def export_sample(path: str | Path, k: int, dest: str | Path, plant: str | None = None) -> Path:
    """Write sample ``k`` as a scenario file that ``harness run`` flies to the same result. Never overwrites."""
    return write_sample(load_campaign(path), k, dest, plant, "choose another --export path")


def write_sample(c: Campaign, k: int, dest: str | Path, plant: str | None = None, instead: str = "") -> Path:
    """Write sample ``k`` of ``c`` as a scenario file (a comment head naming the sample and its values) that
    ``harness run`` flies to the same result. Never overwrites: an existing ``dest`` is refused, saying what
    to do ``instead``."""
    from harness.report.output import write_atomic

    plant = plant or c.base.get("plant", "analytic")
    c.scenario(k, plant)  # refuse an invalid sample with the campaign's message
    raw, values = c.raw_scenario(k, plant)
    dest = Path(dest)
    if dest.exists():
        raise CampaignError(f"{dest}: exists; not overwritten" + (f" ({instead})" if instead else ""))
    head = (f"# sample {k} of campaign {c.spec.name} ({c.source}), seed {raw['seed']}\n"
            + "".join(f"# {p} = {v!r}\n" for p, v in values.items()))
    write_atomic(dest, (head + yaml.safe_dump(raw, sort_keys=False)).encode())
    return dest


def pinned(c: Campaign, values: dict[str, Any]) -> Campaign:
    """``c`` with every dispersed and grid path pinned to ``values`` (``constant``; a ``follow`` stays one) and
    one sample: a point of the campaign's space written in the campaign's own schema. Its sample 0 is that point,
    flown with the scenario seed of ``c``'s sample 0."""
    missing = [p for p in c.paths if p not in values and c.spec.dispersions.get(p, Distribution(constant=0)).follow
               is None]
    if missing:
        raise CampaignError(f"{c.source}: no value given for {', '.join(missing)}")
    doc = c.spec.model_dump(mode="json", exclude_unset=True)
    doc["dispersions"] = {p: (d.model_dump(mode="json", exclude_unset=True) if d.follow is not None
                              else {"constant": _plain(values[p])}) for p, d in c.spec.dispersions.items()}
    doc["dispersions"].update({p: {"constant": _plain(values[p])} for p in c.spec.grid})
    doc.update(samples=1, grid={}, sampling="random")
    spec = validate_fields(CampaignSpec, doc, c.source, CampaignError, "campaign")
    return Campaign(spec, c.base, c.source, c.scenario_path, c.text)


def cmd_campaign(args: argparse.Namespace) -> int:
    """``harness campaign``: fly the campaign into ``--out`` and print the pass rates, or export one sample;
    returns the exit code.
    """
    from harness.errors import UserError
    from harness.interrupt import Interrupted, message

    if args.sample is not None or args.export:
        if args.sample is None or not args.export:
            raise UserError("--sample K and --export PATH go together")
        dest = export_sample(args.file, args.sample, args.export, args.plant)
        print(f"sample {args.sample}: {dest} (fly it with `harness run {dest}`)")
        return 0
    if not args.out:
        raise UserError("--out DIR is required (or --sample K --export PATH)")
    try:
        df = run_campaign(args.file, args.out, plant=args.plant, workers=args.workers, scheduler=args.scheduler)
    except (Interrupted, KeyboardInterrupt) as exc:
        line, code = message(exc)
        print(f"{line.split(';')[0]}; {_kept(Path(args.out))}", file=sys.stderr)
        return code
    from harness.campaign.report import pass_table

    for line in pass_table(df):
        print(line)
    failed = int((df.groupby("sample")["status"].apply(lambda s: (s == "failed").any())).sum()) if len(df) else 0
    print(f"{df['sample'].nunique() if len(df) else 0} samples, {len(df)} rows"
          + (f", {failed} samples failed to fly" if failed else ""))
    print(f"results: {args.out}/results.parquet, report: {args.out}/report.html")
    return 0


def _kept(out: Path) -> str:
    """What an interrupted campaign leaves in ``out``, said truthfully: the finished samples (each part file
    is written whole or not at all) and where, or that none had finished."""
    import pyarrow.parquet as pq

    d = out / PARTS
    n = 0
    for p in sorted(d.glob("*.parquet")) if d.is_dir() else []:
        try:
            n += len(set(pq.read_table(p, columns=["sample"]).column("sample").to_pylist()))
        except Exception:  # noqa: BLE001  a damaged part holds nothing; it is flown again
            continue
    if n:
        return f"{n} finished sample{'s' if n != 1 else ''} kept in {d}/, rerun the same command to fly the rest"
    if (out / MARKER).is_file():
        return f"no sample had finished, none is kept ({out} holds only what starts the campaign); rerun the same " \
               "command to start it"
    return f"no sample had finished and nothing was written ({out} was not created)" if not out.exists() else \
        f"no sample had finished and nothing was written to {out}"


def register_cli(sub) -> None:
    """Add the ``campaign`` subcommand to the command line's subparsers."""
    p = sub.add_parser("campaign", help="fly a Monte Carlo / grid campaign of a scenario, resumably, and report")
    p.add_argument("file", help="campaign YAML file")
    p.add_argument("--out", help="campaign directory (created; a rerun resumes it)")
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores; 0: this process; "
                   f"at most {MAX_WORKERS_PER_CORE} per core)")
    p.add_argument("--scheduler", help="tcp://HOST:PORT of a dask.distributed scheduler, or 'local' for a LocalCluster "
                   f"(needs the [dask] extra: {DASK_EXTRA})")
    p.add_argument("--plant", choices=plant_names(), help="override the base scenario's plant")
    p.add_argument("--sample", type=int, metavar="K", help="with --export: the sample to write out")
    p.add_argument("--export", metavar="PATH", help="write sample K as a scenario YAML file and stop")
    p.set_defaults(func=cmd_campaign)
