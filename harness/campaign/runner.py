"""``harness campaign``: Monte Carlo dispersions and grid sweeps of one scenario.

A campaign file names a base scenario and disperses any of its fields by dotted path into the
scenario's raw mapping (``initial_offset.U_fps``, ``commands.0.size``, ``failures.0.after_s``), so
a field a newer schema adds needs no code here. Each sample is an ordinary scenario, validated by
the same schema before anything flies, and is flown by :func:`harness.run.run_scenario`.

Reproducibility: sample ``k`` is grid cell ``k // samples`` crossed with draw ``r = k % samples``.
The dispersed values of draw ``r`` come from ``SeedSequence([seed, r, 1])`` (and, for Latin
hypercube sampling, the strata permutations from ``SeedSequence([seed])``), so every grid cell sees
the same draws; the scenario's own ``seed`` (sensor noise, turbulence) is the first word of
``SeedSequence([seed, k])``. Nothing depends on the worker, the executor or the order of completion.

Results are written per sample as they finish (``DIR/samples/NNNNNN.json``, atomically), so a killed
campaign rerun with the same command flies only the missing samples. What the executors run is a
function of (campaign, sample indices, plant) -> rows (:func:`fly_samples`): a batched or compiled core
that flies many samples at once drops in as ``run_campaign(..., flyer=core, batch=64)``.
"""
from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import os
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from harness.plants import names as plant_names
from harness.scenario import ScenarioError, parse_scenario, read_yaml, validate_fields

__all__ = ["ANALYTIC_BATCH", "Campaign", "CampaignError", "CampaignSpec", "DIED", "Distribution", "Flyer", "FollowSpec",
           "LognormalSpec", "MARKER", "NormalSpec", "RESERVED", "collect", "export_sample", "finished", "fly_samples",
           "load_campaign", "prepare_out_dir", "run_campaign", "validate_samples"]

MARKER = ".harness-campaign.json"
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
        return int(np.random.SeedSequence([self.spec.seed, k]).generate_state(1)[0])

    def values(self, k: int) -> dict[str, Any]:
        """The dispersed and grid values of sample ``k``, by dotted path."""
        if not 0 <= k < self.n_samples:
            raise CampaignError(f"{self.source}: sample {k} does not exist (the campaign has {self.n_samples}, "
                                f"0 to {self.n_samples - 1})")
        cell, r = divmod(k, self.spec.samples)
        out = dict(zip(self.spec.dispersions, _design(self)[r]))
        if self.spec.grid:
            point = next(itertools.islice(itertools.product(*self.spec.grid.values()), cell, None))
            out.update(zip(self.spec.grid, point))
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
        raw = json.loads(json.dumps(self.base))  # a deep copy of plain data
        values = self.values(k)
        for path, v in values.items():
            _set_path(raw, path, v, self.source)
        if self.spec.controllers:
            raw["controllers"] = list(self.spec.controllers)
            for key in ("paper_jperf", "paper_notes"):
                if isinstance(raw.get(key), dict):
                    raw[key] = {c: x for c, x in raw[key].items() if c in self.spec.controllers}
        raw["name"] = f"{raw.get('name', self.spec.name)}_s{k}"
        raw["seed"] = self.sample_seed(k)
        if plant:
            raw["plant"] = plant
        return raw, values

    def scenario(self, k: int, plant: str | None = None):
        """Sample ``k`` validated by the scenario schema; refused naming the dispersed path and value."""
        raw, values = self.raw_scenario(k, plant)
        try:
            return parse_scenario(raw, "")
        except ScenarioError as exc:
            msg = str(exc).removeprefix(": ")
            field = msg.split(":", 1)[0]
            blamed = [p for p in values if field.startswith(p) or p.startswith(field) or p in msg] or list(values)
            msg = msg.removeprefix("(top level): ")
            given = ", ".join(f"{p} = {values[p]!r}" for p in blamed)
            raise CampaignError(f"{self.source}: sample {k} ({given}) is not a valid scenario: {msg}") from None


_DESIGNS: dict[str, list[list]] = {}


def _design(c: Campaign) -> list[list]:
    """Every draw's values (samples x dispersions), computed once per process."""
    key = c.identity("")
    if key not in _DESIGNS:
        n, dists = c.spec.samples, list(c.spec.dispersions.values())
        u = np.empty((n, len(dists)))
        for r in range(n):
            u[r] = np.random.default_rng([c.spec.seed, r, 1]).random(len(dists))
        if c.spec.sampling == "latin_hypercube":
            perm_rng = np.random.default_rng([c.spec.seed])
            for j in range(len(dists)):  # one draw per stratum of width 1/n in each dimension
                u[:, j] = (perm_rng.permutation(n) + u[:, j]) / n
        cols = [d.ppf(u[:, j]) for j, d in enumerate(dists)]
        _DESIGNS[key] = [[col[r] for col in cols] for r in range(n)]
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


def validate_samples(c: Campaign, plant: str | None = None) -> None:
    """Refuse the campaign before anything flies if any sample is not a valid scenario."""
    for k in range(c.n_samples):
        c.scenario(k, plant)


# ---------------------------------------------------------------- flying samples (runs in the workers)

Flyer = Callable[[Campaign, Sequence[int], str], list[dict]]


def _py(v: Any) -> Any:
    """A plain value for a table cell: numpy scalars unwrapped, lists and mappings as JSON text."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, dict)):
        return json.dumps(v, sort_keys=True)
    return v


def _rows(c: Campaign, k: int, plant: str, outcome=None, reason: str = "", wall_s: float = math.nan) -> list[dict]:
    """One row per controller of sample ``k``: from its outcome, or all ``failed`` with ``reason``."""
    head = {"sample": k, "seed": c.sample_seed(k), **{p: _py(v) for p, v in c.values(k).items()}}
    if outcome is None:
        return [{**head, "controller": name, "plant": plant, "status": "failed", "reason": reason, "verdict": "fail",
                 "jperf": math.nan, "j_normalised": math.nan, "t_end_s": 0.0, "wall_s": wall_s}
                for name in c.controllers]
    rows = []
    for r in outcome.runs:
        row = {**head, "controller": r.controller, "plant": r.plant, "status": r.status, "reason": r.reason,
               "verdict": r.verdict, "jperf": _py(r.info.get("jperf", math.nan)),
               "j_normalised": _py(r.info.get("j_normalised", math.nan)), "t_end_s": r.t_end}
        for key in ("final_U_error_fps", "final_theta_error_deg"):
            row[key] = _py(r.info.get(key, math.nan))
        row.update({f"metrics.{name}": _py(v) for name, v in r.metrics.items()})
        # None: not judged on this run (undetermined, waived, not defined in turbulence), not a failure
        row.update({f"criteria.{name}.passed": None if v.get("passed") is None else bool(v.get("passed"))
                    for name, v in r.criteria.items() if isinstance(v, dict) and "passed" in v})
        row["wall_s"] = wall_s
        rows.append(row)
    return rows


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

    return [row for rows in batched(list(indices), lambda k: _fly(c, [k], plant)) for row in rows]


def _worker_init(threads: int, c: Campaign | None = None, plant: str = "") -> None:
    """A pool worker's compiled batches use ``threads`` cores (its share), so workers x threads = cores.
    Given the campaign, the worker flies sample 0 for two steps: its first real sample then starts at
    full speed (kernels loaded from numba's cache, the critic read), while the parent is still busy."""
    from aircraft_models.jit import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    if c is not None:
        from harness.run import run_scenario

        try:
            sc = c.scenario(0, plant)
            run_scenario(sc.model_copy(update={"duration_s": 2 * sc.dt_s}), plant)
        except Exception:  # noqa: BLE001  a warm-up only: the real flight reports what is wrong
            pass


def _fly(c: Campaign, indices: Sequence[int], plant: str) -> list[dict]:
    from harness.run import run_scenario

    out = []
    for k in indices:
        t0 = time.perf_counter()
        try:
            outcome = run_scenario(c.scenario(k, plant), plant)
            out += _rows(c, k, plant, outcome, wall_s=time.perf_counter() - t0)
        except Exception as exc:  # a trim that fails at a dispersed condition, a plant that cannot start...
            last = traceback.extract_tb(exc.__traceback__)[-1]
            why = f"{type(exc).__name__}: {exc} ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})"
            out += _rows(c, k, plant, reason=why, wall_s=time.perf_counter() - t0)
    return out


# ---------------------------------------------------------------- the output directory

def _sample_file(out: Path, k: int) -> Path:
    return out / "samples" / f"{k:07d}.json"


def prepare_out_dir(out: Path, c: Campaign, plant: str) -> None:
    """Claim ``out`` for this campaign: new or empty, or already ours for the same campaign and plant."""
    from harness.report.output import write_atomic

    marker = out / MARKER
    ident = c.identity(plant)
    if out.exists() and not out.is_dir():
        raise CampaignError(f"{out}: exists and is not a directory")
    if marker.exists():
        try:
            doc = json.loads(marker.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise CampaignError(f"{out}: unreadable {MARKER} ({exc}); choose another --out") from None
        if doc.get("identity") != ident:
            raise CampaignError(f"{out}: holds campaign {doc.get('campaign')!r} on plant {doc.get('plant')!r} "
                                f"with other "
                                "settings (its samples would not match this campaign); choose another --out")
        return
    if out.exists() and any(out.iterdir()):
        raise CampaignError(f"{out}: exists, is not empty and was not written by `harness campaign`; "
                            "choose another --out")
    doc = {"tool": "harness campaign", "campaign": c.spec.name, "plant": plant, "identity": ident}
    write_atomic(marker, (json.dumps(doc, indent=1) + "\n").encode())


def finished(out: Path, c: Campaign) -> set[int]:
    """Samples whose rows are on disk."""
    done = set()
    d = out / "samples"
    if d.is_dir():
        for p in d.glob("*.json"):
            if p.stem.isdigit() and int(p.stem) < c.n_samples and _read_sample(p) is not None:
                done.add(int(p.stem))
    return done


def _read_sample(p: Path) -> list[dict] | None:
    """A sample file's rows, or None for one a crash left unreadable (it is flown again)."""
    try:
        rows = json.loads(p.read_text())["rows"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return rows if isinstance(rows, list) and rows else None


def _write_sample(samples_fd: int, k: int, rows: list[dict]) -> None:
    """Through a temporary file and a rename, so a killed campaign leaves whole files or none. Without the
    fsync of results.write_atomic (20 ms a sample on a busy disk): after a power cut, rerunning re-flies
    what the disk lost, while the atomic rename still never exposes a half-written file. Both calls are
    relative to ``samples_fd``, the open samples directory (a quarter of the cost of path calls)."""
    name = f"{k:07d}.json"
    tmp = f".{name}.{os.getpid()}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644, dir_fd=samples_fd)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(json.dumps({"sample": k, "rows": rows}).encode())
        os.replace(tmp, name, src_dir_fd=samples_fd, dst_dir_fd=samples_fd)
    except BaseException:
        try:
            os.unlink(tmp, dir_fd=samples_fd)
        except FileNotFoundError:
            pass
        raise


def collect(out: Path, c: Campaign, fresh: dict[int, list[dict]] | None = None):
    """The results table from the per-sample files (or ``fresh``, the rows just written to them): one row
    per sample and controller, in order."""
    import pandas as pd

    fresh = fresh or {}
    rows = []
    for k in range(c.n_samples):
        rows += fresh[k] if k in fresh else _read_sample(_sample_file(out, k)) or []
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    for col in df.columns:
        if col.startswith("criteria."):
            df[col] = df[col].astype("boolean")
    df = df.sort_values(["sample", "controller"], kind="stable").reset_index(drop=True)
    return df


# ---------------------------------------------------------------- executors

# Each executor flies "batches" (tuples of sample indices; one sample each unless run_campaign is given
# batch > 1 for a core that flies many samples at once) and hands each batch's rows to on_rows.
DIED = "the worker process died flying this sample (killed or crashed)"


def _in_process(c, batches, plant, on_rows, flyer) -> None:
    for b in batches:
        on_rows(b, flyer(c, list(b), plant))


def _new_pool(workers: int, c: Campaign | None = None, plant: str = ""):
    """A pool of ``workers`` processes, each with its share of the cores; given the campaign,
    its processes start now (importing the harness, loading the compiled kernels and the critic by flying
    sample 0 for two steps) while this process goes on, e.g. validating the samples."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    threads = max(1, (os.cpu_count() or 1) // workers)
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(_start_method()),
                             initializer=_worker_init, initargs=(threads, c, plant))
    if c is not None:
        for _ in range(workers):  # a process is spawned per submitted task, up to max_workers
            ex.submit(int)
    return ex


def _start_method() -> str:
    """``fork`` where it is safe and available: one thread in this process and numba's thread pool not
    started (a forked worker has the harness imported: about a second less per worker than a spawned one,
    which imports it again); else ``spawn``."""
    import multiprocessing
    import threading

    if "fork" not in multiprocessing.get_all_start_methods() or threading.active_count() > 1:
        return "spawn"
    try:
        from numba.np.ufunc import parallel
    except ImportError:
        return "spawn"
    return "spawn" if getattr(parallel, "_is_initialized", True) else "fork"


def _process_pool(c, batches, plant, workers, on_rows, flyer, first=None) -> None:
    """A process pool (``first``: one already started by :func:`_new_pool`). At most two
    batches per worker are in flight, so when a worker dies (the pool breaks) only those few are
    suspects: each of their samples is flown again alone, and one that kills its worker again is
    recorded failed. The rest go on in a new pool."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    pending = deque(batches)
    while pending:
        suspects: list[int] = []
        ex, first = first or _new_pool(workers), None
        inflight: dict = {}
        try:
            while pending or inflight:
                while pending and len(inflight) < 2 * workers:
                    b = pending.popleft()
                    inflight[ex.submit(flyer, c, list(b), plant)] = b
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
        finally:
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
                on_rows((k,), rows)
        finally:
            if alone is not None:
                alone.shutdown(wait=True, cancel_futures=True)


def _dask(c, batches, plant, scheduler, workers, on_rows, flyer) -> str:
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError, ValueError) as exc:
            raise CampaignError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    try:
        address = client.scheduler.address
        tag = c.identity(plant)[:12]
        futures = {client.submit(flyer, c, list(b), plant, key=f"harness-campaign-{tag}-{b[0]}-{len(b)}"): b
                   for b in batches}
        for f in as_completed(futures):
            b = futures[f]
            try:
                rows = f.result()
            except Exception as exc:  # KilledWorker: the batch took down its worker(s)
                rows = [r for k in b for r in _rows(c, k, plant, reason=f"{type(exc).__name__}: {exc}")]
            on_rows(b, rows)
            f.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return address


#: analytic samples per batch by default: enough to keep a batch's compiled flights stepping together in one
#: process, few enough that the pool's last batches end together (1000 samples, 2 workers: 8.7 s, 9.2 s at 50)
ANALYTIC_BATCH = 20


def run_campaign(path: str | Path, out_dir: str | Path, *, plant: str | None = None, workers: int | None = None,
                 scheduler: str | None = None, progress: bool = True, flyer: Flyer = fly_samples,
                 batch: int | None = None, report: bool = True):
    """Fly every missing sample of the campaign at ``path`` into ``out_dir`` and write the results table,
    ``campaign.json`` and the report; returns the table (pandas), one row per sample and controller.

    ``workers``: processes of the local pool (default all cores; 0 flies in this process), or of the
    LocalCluster with ``scheduler="local"``; ``scheduler="tcp://host:port"`` uses that dask cluster.
    ``flyer(campaign, indices, plant) -> rows`` flies the samples (default :func:`fly_samples`); each call
    gets up to ``batch`` samples, so a core that flies many samples at once drops in here. The default
    ``batch`` is 1 on JSBSim and, on the analytic plant, enough samples per worker to keep the compiled
    batches long (:data:`ANALYTIC_BATCH`, fewer when there are fewer samples).

    Parameters
    ----------
    path : str or Path
        The campaign file.
    out_dir : str or Path
        The campaign directory: new, empty, or one this campaign (same definition, base scenario, plant) wrote,
        which is resumed; anything else raises CampaignError.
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
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 0:
        raise CampaignError(f"--workers {workers}: must be 0 or more")
    pool = _new_pool(workers, c, plant) if workers and not scheduler and flyer is fly_samples else None
    samples_fd, bar = None, None
    try:  # from here on the pool, the samples directory and the progress bar are released on any exit
        validate_samples(c, plant)
        out = Path(out_dir)
        prepare_out_dir(out, c, plant)
        done = finished(out, c)
        todo = [k for k in range(c.n_samples) if k not in done]
        if batch is None:
            per = max(1, -(-len(todo) // max(1, workers or 1)))
            batch = min(ANALYTIC_BATCH, per) if plant == "analytic" else 1
        batches = [tuple(todo[i:i + batch]) for i in range(0, len(todo), max(1, batch))]
        (out / "samples").mkdir(exist_ok=True)
        samples_fd = os.open(out / "samples", os.O_RDONLY | os.O_DIRECTORY)
        from tqdm import tqdm

        bar = tqdm(total=c.n_samples, initial=len(done), desc=f"{c.spec.name} ({plant})", unit="sample",
                   disable=not progress, file=sys.stderr, mininterval=0.5 if sys.stderr.isatty() else 5.0,
                   smoothing=0.1, dynamic_ncols=True)
        failed_now = 0
        fresh: dict[int, list[dict]] = {}  # the rows written now, so the table is not read back from disk

        def on_rows(batch: tuple[int, ...], rows: list[dict]) -> None:
            nonlocal failed_now
            by_sample: dict[int, list[dict]] = {k: [] for k in batch}
            for r in rows:
                by_sample.setdefault(r["sample"], []).append(r)
            for k in batch:
                got = by_sample[k] or _rows(c, k, plant, reason="the flyer returned no rows for this sample")
                _write_sample(samples_fd, k, got)
                fresh[k] = got
                failed_now += any(r["status"] == "failed" for r in got)
            bar.update(len(batch))

        t0 = time.perf_counter()
        executor: dict[str, Any]
        if scheduler:
            address = _dask(c, batches, plant, scheduler, workers or (os.cpu_count() or 1), on_rows, flyer) \
                if todo else scheduler
            executor = {"kind": "dask.distributed", "scheduler": scheduler, "address": address}
        elif workers == 0:
            _in_process(c, batches, plant, on_rows, flyer)
            executor = {"kind": "in-process"}
        else:
            if todo:
                _process_pool(c, batches, plant, workers, on_rows, flyer, pool)
                pool = None
            executor = {"kind": "process pool", "workers": workers}
    finally:
        if bar is not None:
            bar.close()
        if samples_fd is not None:
            os.close(samples_fd)
        if pool is not None:  # refused, nothing left to fly, or interrupted before it flew
            pool.shutdown(wait=False, cancel_futures=True)
    wall = time.perf_counter() - t0
    df = collect(out, c, fresh)
    _write_outputs(out, c, df, plant, {
        "executor": executor,
        "timing": {"started_utc": datetime.fromtimestamp(started, UTC).isoformat(timespec="seconds"),
                   "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"),
                   "flying_wall_s": wall, "samples_flown_now": len(todo), "samples_already_done": len(done),
                   "samples_failed_now": failed_now},
    }, report)
    return df


def _write_outputs(out: Path, c: Campaign, df, plant: str, run_info: dict, report: bool) -> None:
    import io

    from harness.provenance import versions
    from harness.report.output import write_atomic

    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    write_atomic(out / "results.parquet", buf.getvalue())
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
    from harness.report.output import write_atomic

    c = load_campaign(path)
    plant = plant or c.base.get("plant", "analytic")
    c.scenario(k, plant)  # refuse an invalid sample with the campaign's message
    raw, values = c.raw_scenario(k, plant)
    dest = Path(dest)
    if dest.exists():
        raise CampaignError(f"{dest}: exists; not overwritten (choose another --export path)")
    head = (f"# sample {k} of campaign {c.spec.name} ({c.source}), seed {raw['seed']}\n"
            + "".join(f"# {p} = {v!r}\n" for p, v in values.items()))
    write_atomic(dest, (head + yaml.safe_dump(raw, sort_keys=False)).encode())
    return dest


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
        print(f"{line.split(';')[0]}; the finished samples are kept in {args.out}/samples/, rerun the same "
              "command to fly the rest", file=sys.stderr)
        return code
    from harness.campaign.report import pass_table

    for line in pass_table(df):
        print(line)
    failed = int((df.groupby("sample")["status"].apply(lambda s: (s == "failed").any())).sum()) if len(df) else 0
    print(f"{df['sample'].nunique() if len(df) else 0} samples, {len(df)} rows"
          + (f", {failed} samples failed to fly" if failed else ""))
    print(f"results: {args.out}/results.parquet, report: {args.out}/report.html")
    return 0


def register_cli(sub) -> None:
    """Add the ``campaign`` subcommand to the command line's subparsers."""
    p = sub.add_parser("campaign", help="fly a Monte Carlo / grid campaign of a scenario, resumably, and report")
    p.add_argument("file", help="campaign YAML file")
    p.add_argument("--out", help="campaign directory (created; a rerun resumes it)")
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores; 0: this process)")
    p.add_argument("--scheduler", help="tcp://HOST:PORT of a dask.distributed scheduler, or 'local' for a LocalCluster")
    p.add_argument("--plant", choices=plant_names(), help="override the base scenario's plant")
    p.add_argument("--sample", type=int, metavar="K", help="with --export: the sample to write out")
    p.add_argument("--export", metavar="PATH", help="write sample K as a scenario YAML file and stop")
    p.set_defaults(func=cmd_campaign)
