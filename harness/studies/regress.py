"""``harness regress``: fly a regression suite, compare every run with a stored baseline, report.

A **suite** (``regression/nightly.yaml``) lists scenario entries (each flown on the plants it
names, every controller of the scenario) and campaign entries (run through
``harness.campaign.runner.run_campaign``, summarised per controller), with tolerances:

- ``metrics``: per metric name (exact, then shell-style patterns such as ``metrics.*``, then
  ``"*"``, else :data:`FALLBACK_TOLERANCE`), ``{abs, rel}``: a value passes if
  ``|value - baseline| <= abs + rel * |baseline|``. The metrics of a run are its costs and final
  errors (``RunResult.info``: ``jperf``, ``j_normalised``, ...), its verdict metrics
  (``metrics.<name>`` from ``RunResult.metrics``, ``criteria.<name>`` the value of each
  criterion) and ``t_end_s``. ``status`` and ``verdict`` must be equal.
- ``traces``: per channel ``{abs, rel}`` (else :data:`FALLBACK_TOLERANCE`): the largest difference
  of the decimated trace must be ``<= abs + rel * (peak-to-peak of the baseline channel)``.

Suite defaults apply to every entry; an entry's ``tolerances`` override them key by key.

A **baseline** directory holds ``baseline.json`` (every case's status, verdict and metrics, the
suite's decimation, and :func:`harness.provenance.versions` of the run that wrote it) and
``traces/<entry>__<plant>.parquet`` (every ``decimate``-th sample of the core channels, float64, so
a baseline meets itself exactly; the ``traces/*.csv.gz`` of older baselines are still read). A trace
that ``baseline.json`` names but that is missing or unreadable fails its cases, naming the file: it is
never a silent pass. A ``baseline.json`` that is not one (not UTF-8 JSON, a field of the wrong type)
is bad input.
``--update-baseline`` writes it (with ``--only``/``--plant``, only those cases are replaced).
A baseline written with another jsbsim or numpy is reported as a version mismatch with the
differences: a failing test case of its own (exit 1), so neither a pass nor a failure against it
goes unexplained.

A case whose run is ``undetermined`` (harness/judge/verdicts.py: no criterion failed, one could not be
judged) and that is within tolerance of its baseline is reported as JUnit ``<skipped message="REASON">``
and counted apart in the text summary and the HTML page; it does not fail the suite. Its verdict is
compared like any other: a verdict that moved from ``pass`` to ``undetermined`` is a regression. A
scenario whose last event leaves no final window is warned about on stderr before anything flies.

Exit codes: 0 every case within tolerance (undetermined ones included), 1 a regression (or a version
mismatch, or a case with no baseline), 2 bad input (nothing written).
"""
from __future__ import annotations

import argparse
import fnmatch
import json
import math
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from harness.judge.verdicts import UNDETERMINED
from harness.plants import PlantName
from harness.plants import names as plant_names
from harness.provenance import versions
from harness.report.htmlpage import esc, figure_png, img, page, table
from harness.report.output import StagedOutput, atomic_dir, write_atomic
from harness.report.results import fmt as _fmt

__all__ = ["BASELINE_FORMAT", "BaselineCase", "BaselineFile", "BaselineTraceError", "CHECKED_VERSIONS", "CampaignEntry",
           "Case", "CaseResult", "Entry", "FALLBACK_TOLERANCE", "MAX_BASELINE_BYTES", "Moved", "NOT_DEFINITION",
           "NOISE_RATIO", "ScenarioEntry", "Suite", "TRACE_CHANNELS", "TRACE_FILE", "Tolerance", "Tolerances", "UNITS",
           "baseline_trace", "compare_case", "definition_sha256", "existing_baseline", "fly_campaign", "fly_scenario",
           "html_report", "junit_xml", "load_suite", "read_baseline", "run_metrics", "select", "version_differences",
           "write_baseline"]

BASELINE_FORMAT = 1
#: versions whose change is reported against a baseline (the physics depends on them)
CHECKED_VERSIONS = ("jsbsim", "numpy")
#: channels stored in the baseline traces
TRACE_CHANNELS = ("U_fps", "W_fps", "Q_dps", "theta_deg", "elevator_deg", "thrust_lbf")
UNITS = {"U_fps": "ft/s", "W_fps": "ft/s", "Q_dps": "deg/s", "theta_deg": "deg", "elevator_deg": "deg",
         "thrust_lbf": "lbf"}
Plant = PlantName


# -- the suite file -----------------------------------------------------------------------
class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)  # strict: "20" is not a number


class Tolerance(_Model):
    """An accepted difference: ``abs`` plus ``rel`` times a scale (:meth:`limit`)."""

    abs: Annotated[float, Field(ge=0, description="absolute tolerance, the metric's or channel's units")] = 0.0
    rel: Annotated[float, Field(ge=0, description="relative tolerance (of |baseline|, or of a trace's range)")] = 0.0

    def limit(self, scale: float) -> float:
        """The accepted difference for a quantity of size ``scale`` (a metric's baseline, a trace's range)."""
        return self.abs + self.rel * abs(scale)


class Tolerances(_Model):
    """Tolerances by metric name (or fnmatch pattern, ``*`` for the rest) and by trace channel."""

    metrics: dict[str, Tolerance] = Field(default_factory=dict, description="metric name or pattern -> tolerance")
    traces: dict[str, Tolerance] = Field(default_factory=dict, description="channel -> tolerance")

    def merged(self, over: "Tolerances | None") -> "Tolerances":
        """These tolerances with ``over``'s entries taking precedence (an entry's over the suite's)."""
        if over is None:
            return self
        return Tolerances(metrics={**self.metrics, **over.metrics}, traces={**self.traces, **over.traces})

    def for_metric(self, name: str) -> Tolerance:
        """The tolerance of metric ``name``: its own, else the first pattern it matches, else ``*``, else
        :data:`FALLBACK_TOLERANCE`.
        """
        if name in self.metrics:
            return self.metrics[name]
        for pattern, tol in self.metrics.items():
            if pattern != "*" and fnmatch.fnmatchcase(name, pattern):
                return tol
        return self.metrics.get("*", FALLBACK_TOLERANCE)

    def for_channel(self, channel: str) -> Tolerance:
        """The tolerance of trace channel ``channel``, else :data:`FALLBACK_TOLERANCE`."""
        return self.traces.get(channel, FALLBACK_TOLERANCE)


#: what a metric or channel the suite gives no tolerance for must meet: a rerun of the same physics
FALLBACK_TOLERANCE = Tolerance(abs=1e-9, rel=1e-6)


class ScenarioEntry(_Model):
    """A scenario of a suite: its file (relative to the suite), and plants and tolerances over the suite's."""

    scenario: str = Field(description="scenario file, relative to the suite file")
    plants: list[Plant] | None = None
    tolerances: Tolerances | None = None


class CampaignEntry(_Model):
    """A campaign of a suite: its file (relative to the suite), and plants and tolerances over the suite's."""

    campaign: str = Field(description="campaign file, relative to the suite file (harness.campaign.runner)")
    plants: list[Plant] | None = None
    tolerances: Tolerances | None = None


class Suite(_Model):
    """A regression suite file, validated: its plants, the trace decimation, the tolerances, and the
    scenarios and campaigns it flies.
    """

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    plants: Annotated[list[Plant], Field(min_length=1)] = ["analytic"]
    decimate: Annotated[int, Field(ge=1, description="keep every n-th trace sample in the baseline")] = 20
    tolerances: Tolerances = Tolerances()
    scenarios: list[ScenarioEntry] = []
    campaigns: list[CampaignEntry] = []


@dataclass
class Entry:
    """One resolved suite entry: a scenario or a campaign, with its plants and tolerances."""

    name: str
    kind: str  # "scenario" | "campaign"
    path: Path
    plants: Sequence[str]
    tolerances: Tolerances
    scenario: Any = None  # the loaded Scenario


def load_suite(path: str | Path) -> tuple[Suite, list[Entry]]:
    """Read and validate a suite file and every scenario it names: (the suite, its entries); a campaign
    file is only checked to exist. Raises UserError naming the file and the field.
    """
    from harness.errors import UserError
    from harness.scenario import load_scenario, read_yaml, validate_fields

    path = Path(path)
    _, raw = read_yaml(path, UserError, "suite")
    suite = validate_fields(Suite, raw, str(path), UserError, "suite")
    entries: list[Entry] = []
    for e in suite.scenarios:
        sc = load_scenario(path.parent / e.scenario)
        entries.append(Entry(sc.name, "scenario", path.parent / e.scenario, e.plants or suite.plants,
                             suite.tolerances.merged(e.tolerances), sc))
    for i, c in enumerate(suite.campaigns):
        p = path.parent / c.campaign
        if not p.is_file():
            raise UserError(f"{path}: campaigns.{i}.campaign: no file {p}")
        entries.append(Entry(p.stem, "campaign", p, c.plants or suite.plants, suite.tolerances.merged(c.tolerances)))
    names = [e.name for e in entries]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise UserError(f"{path}: entry {dup[0]!r} is listed more than once")
    if not entries:
        raise UserError(f"{path}: the suite lists no scenarios or campaigns")
    return suite, entries


def _run_campaign_api():
    """``harness.campaign.runner.run_campaign``, imported only when a suite has campaign entries."""
    from harness.errors import UserError

    try:
        from harness.campaign.runner import run_campaign  # type: ignore[import-not-found]
    except ImportError as exc:
        raise UserError("campaign entries need harness.campaign.runner.run_campaign (the campaign runner), which this "
                        f"installation lacks ({exc})") from None
    return run_campaign


# -- flying -------------------------------------------------------------------------------
@dataclass
class Case:
    """One scenario x plant x controller (or campaign x plant x controller) and what it produced."""

    entry: str
    plant: str
    controller: str
    status: str
    verdict: str
    metrics: dict[str, float]
    seconds: float = 0.0
    trace: Any = None  # pandas DataFrame of the decimated core channels, or None
    definition_sha256: str = ""  # :func:`definition_sha256` of the scenario: tells a changed input from changed code
    verdict_reason: str = ""  # why the run is undetermined (or its first failing criterion); "" for a pass

    @property
    def id(self) -> str:
        """``entry/plant/controller``: the case's key in the baseline."""
        return f"{self.entry}/{self.plant}/{self.controller}"


def _num(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def run_metrics(r) -> dict[str, float]:
    """The compared numbers of one run: costs and final errors, verdict metrics, criteria values."""
    out: dict[str, float] = {"t_end_s": float(r.t_end)}
    for k, v in r.info.items():
        if (x := _num(v)) is not None:
            out[k] = x
    for k, v in (getattr(r, "metrics", None) or {}).items():
        if (x := _num(v)) is not None:
            out[f"metrics.{k}"] = x
    for k, c in (getattr(r, "criteria", None) or {}).items():
        if isinstance(c, dict) and (x := _num(c.get("value"))) is not None:
            out[f"criteria.{k}"] = x
    return out


def _decimated(r, n: int):
    import pandas as pd

    idx = slice(None, None, n)
    return pd.DataFrame({"t_s": r.t[idx], **{c: r.channels[c][idx] for c in TRACE_CHANNELS if c in r.channels}})


#: scenario fields that do not enter what a case flies or how it is judged (texts, other commands' settings)
NOT_DEFINITION = frozenset({"description", "paper_notes", "paper_jperf", "fidelity_tolerance"})


def definition_sha256(scenario) -> str:
    """sha256 of what the scenario sets: its fields that differ from the schema's defaults (canonical JSON),
    without :data:`NOT_DEFINITION`.

    Not the full dump: a field the schema gains later (with a default: ``fidelity_tolerance`` made every
    shipped case read as changed), a reworded description or a file that spells out a default does not
    change it, so "the scenario definition changed" is said only when it did."""
    import hashlib

    data = scenario.model_dump(mode="json", exclude_defaults=True, exclude=set(NOT_DEFINITION))
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def fly_scenario(entry: Entry, plant: str, decimate: int, progress=None) -> list[Case]:
    """Fly an entry's scenario on ``plant``: one :class:`Case` per controller, with its metrics, its trace
    (every ``decimate``-th sample) and the :func:`definition_sha256` of the scenario as flown.
    """
    from harness.run import run_scenario

    t0 = time.perf_counter()
    outcome = run_scenario(entry.scenario, plant, progress)
    each = (time.perf_counter() - t0) / max(1, len(outcome.runs))
    sha = definition_sha256(entry.scenario)
    return [Case(entry.name, plant, r.controller, r.status, getattr(r, "verdict", "") or "", run_metrics(r), each,
                 _decimated(r, decimate), sha, getattr(r, "verdict_reason", "") or "") for r in outcome.runs]


def fly_campaign(entry: Entry, plant: str, work_dir: Path, progress: bool = False) -> list[Case]:
    """A campaign's results table summarised per controller: mean and max of every numeric column,
    the fraction of samples not ``ok`` and the fraction whose verdict is ``fail``; ``progress`` shows the
    campaign runner's bar of samples."""
    run_campaign = _run_campaign_api()
    t0 = time.perf_counter()
    # no campaign report: only the table is compared, and its figures took a third of the campaigns' time
    df = run_campaign(entry.path, work_dir / f"{entry.name}__{plant}", plant=plant, progress=progress, report=False)
    seconds = time.perf_counter() - t0
    groups = df.groupby("controller") if "controller" in df.columns else [("all", df)]
    cases = []
    skip = {"sample", "seed", "index", "sample_index", "wall_s"}  # identity and timing, not results
    for ctrl, g in groups:
        m: dict[str, float] = {"samples": float(len(g))}
        for col in g.columns:
            if col in skip or col == "controller":
                continue
            s = g[col]
            if s.dtype.kind in "if":
                m[f"{col}.mean"], m[f"{col}.max"] = float(s.mean()), float(s.max())
        if "status" in g.columns:
            m["not_ok_fraction"] = float((g["status"] != "ok").mean())
        if "verdict" in g.columns:
            m["fail_fraction"] = float((g["verdict"] == "fail").mean())
        cases.append(Case(entry.name, plant, str(ctrl), "ok", "", m, seconds / max(1, len(groups))))
    return cases


# -- the baseline --------------------------------------------------------------------------
def _trace_file(entry: str, plant: str) -> str:
    return f"traces/{entry}__{plant}.parquet"


#: the trace files a baseline may name: the current format and the gzipped CSV of older baselines
TRACE_FILE = r"^traces/[A-Za-z0-9_.-]+__(analytic|jsbsim)\.(parquet|csv\.gz)$"
#: a baseline.json larger than this is not one (the nightly suite's is about 1 MB)
MAX_BASELINE_BYTES = 64 * 2**20


class BaselineCase(BaseModel):
    """One case of ``baseline.json``, checked when read so that a damaged file is one line, not a traceback."""

    model_config = ConfigDict(extra="allow", strict=True)

    entry: str
    plant: str
    controller: str
    status: str
    verdict: str
    metrics: dict[str, float | None]
    trace: Annotated[str, Field(pattern=TRACE_FILE)] | None = None
    scenario_sha256: str = ""


class BaselineFile(BaseModel):
    """``baseline.json`` as read: its format, its cases and the suite's decimation, checked by type."""

    model_config = ConfigDict(extra="allow", strict=True)

    format: Literal[1]
    cases: dict[str, BaselineCase]
    decimate: Annotated[int, Field(ge=1)] | None = None
    versions: dict[str, Any] = {}
    created_utc: str = "?"


def read_baseline(directory: Path) -> dict:
    """The ``baseline.json`` of a baseline directory, checked field by field; raises UserError if it is
    missing, unreadable, damaged or of another format.
    """
    from harness.errors import UserError
    from harness.scenario import first_error

    path = Path(directory) / "baseline.json"
    try:
        if not path.is_file():
            raise UserError(f"{directory}: no baseline here (no baseline.json); write one with --update-baseline")
        with open(path, "rb") as f:
            blob = f.read(MAX_BASELINE_BYTES + 1)
    except OSError as exc:
        raise UserError(f"{path}: not a readable baseline: {exc.strerror or exc}") from None
    if len(blob) > MAX_BASELINE_BYTES:
        raise UserError(f"{path}: above {MAX_BASELINE_BYTES} bytes, not a baseline")
    try:
        data = json.loads(blob.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: not a baseline: not UTF-8 text (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise UserError(f"{path}: not a readable baseline: {exc}") from None
    except RecursionError:
        raise UserError(f"{path}: not a readable baseline: nested too deeply") from None
    if not isinstance(data, dict) or type(data.get("format")) is not int or data["format"] != BASELINE_FORMAT \
            or not isinstance(data.get("cases"), dict):  # type(): True == 1, but ``format: true`` is not format 1
        raise UserError(f"{path}: not a baseline of format {BASELINE_FORMAT}")
    try:
        checked = BaselineFile.model_validate(data)
    except ValidationError as exc:
        raise UserError(f"{path}: a damaged baseline: {first_error(exc)}") from None
    for cid, case in checked.cases.items():
        if cid != f"{case.entry}/{case.plant}/{case.controller}":
            raise UserError(f"{path}: a damaged baseline: case {cid!r} holds {case.entry}/{case.plant}/"
                            f"{case.controller}")
    return data


class BaselineTraceError(Exception):
    """A trace the baseline names that is missing or cannot be read; fails the cases it belongs to."""


def baseline_trace(directory: Path, rel: str, controller: str):
    """The decimated baseline trace of ``controller`` in ``directory/rel`` (pandas, without the controller
    column; Parquet, or the CSV.gz of older baselines); :class:`BaselineTraceError` naming the file if it
    is missing, unreadable or lacks the controller."""
    import numpy as np
    import pandas as pd

    p = Path(directory) / rel
    if not p.is_file():
        raise BaselineTraceError(f"{p}: missing; baseline.json names it, so no trace was compared "
                                 "(restore it, or regenerate the baseline with --update-baseline)")
    try:
        df = pd.read_parquet(p) if rel.endswith(".parquet") else pd.read_csv(p)
    except Exception as exc:  # noqa: BLE001  a damaged file fails in gzip, zlib, the CSV parser or arrow alike
        raise BaselineTraceError(f"{p}: unreadable ({type(exc).__name__}: {exc}); no trace was compared "
                                 "(regenerate the baseline with --update-baseline)") from None
    if "controller" not in df or "t_s" not in df:
        raise BaselineTraceError(f"{p}: not a baseline trace (no controller or t_s column)")
    df = df[df.controller == controller].drop(columns="controller").reset_index(drop=True)
    if df.empty:
        raise BaselineTraceError(f"{p}: holds no trace of {controller}")
    bad = [c for c in df.columns if not np.issubdtype(df[c].dtype, np.number)]
    if bad:
        raise BaselineTraceError(f"{p}: column {bad[0]} is not numeric (a damaged trace)")
    return df


def write_baseline(directory: Path, suite: Suite, cases: list[Case], replace_all: bool,
                   target: StagedOutput | None = None) -> None:
    """baseline.json and traces/; with ``replace_all`` False the cases not flown now are kept."""
    import pandas as pd

    directory = Path(directory)
    old = existing_baseline(directory)
    flown = {(c.entry, c.plant) for c in cases}
    kept = {} if replace_all else {k: v for k, v in old["cases"].items()
                                   if (v["entry"], v["plant"]) not in flown}
    data = {
        "format": BASELINE_FORMAT, "suite": suite.name, "decimate": suite.decimate,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"), "versions": versions(),
        "cases": {**kept, **{c.id: {"entry": c.entry, "plant": c.plant, "controller": c.controller,
                                    "status": c.status, "verdict": c.verdict,
                                    "verdict_reason": c.verdict_reason,  # for the reader: not compared
                                    "metrics": {k: (v if math.isfinite(v) else None) for k, v in c.metrics.items()},
                                    "trace": _trace_file(c.entry, c.plant) if c.trace is not None else None,
                                    # a new key: the "definition_sha256" of older baselines hashed the
                                    # full dump, defaults included, and cannot be compared with this
                                    "scenario_sha256": c.definition_sha256}
                             for c in cases}},
    }
    if not replace_all and old.get("versions") and old["versions"] != data["versions"]:
        data["kept_cases_versions"] = old["versions"]  # the cases kept were written by another run
    with atomic_dir(target or directory) as tmp:
        (tmp / "traces").mkdir()
        keep_files = {v["trace"] for v in kept.values() if v.get("trace")}
        for rel in keep_files:
            src = directory / rel
            if src.is_file():
                (tmp / rel).write_bytes(src.read_bytes())
        for (entry, plant) in sorted(flown):
            frames = []
            for c in cases:
                if (c.entry, c.plant) == (entry, plant) and c.trace is not None:
                    frames.append(c.trace.assign(controller=c.controller)[["controller", *c.trace.columns]])
            if frames:  # Parquet float64: the trace read back is the trace flown, bit for bit
                pd.concat(frames, ignore_index=True).to_parquet(tmp / _trace_file(entry, plant), index=False,
                                                                  compression="zstd")  # 14% below snappy
        (tmp / "baseline.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


def existing_baseline(directory: Path) -> dict:
    """The baseline already in ``directory`` (empty if none); refuses a directory holding anything else."""
    from harness.errors import UserError

    directory = Path(directory)
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        if not (directory / "baseline.json").is_file():
            raise UserError(f"{directory}: exists and is not a baseline directory (no baseline.json); "
                            "refusing to overwrite it")
        return read_baseline(directory)
    return {"cases": {}}


def version_differences(baseline: dict, now: dict) -> list[str]:
    """The checked versions that differ between a baseline and this installation, as sentences."""
    then = baseline.get("versions", {})
    return [f"{k}: baseline {then.get(k, 'unrecorded')}, now {now.get(k, 'not installed')}"
            for k in CHECKED_VERSIONS if then.get(k) != now.get(k)]


# -- comparing -----------------------------------------------------------------------------
@dataclass
class Moved:
    """One compared quantity: a metric or a trace channel, its baseline, its value and the tolerance."""

    what: str  # metric name, or "trace:<channel>", or "status" / "verdict"
    baseline: Any
    value: Any
    limit: float | None
    ratio: float  # |difference| / limit (inf if the limit is 0 and they differ)
    t_s: float | None = None  # for a trace: when the largest difference occurs
    text: str = ""  # the whole message, for a problem that is not a difference (a missing trace file)

    @property
    def failed(self) -> bool:
        """Beyond its tolerance (``ratio`` above 1)."""
        return self.ratio > 1.0

    def message(self) -> str:
        """One line: the baseline, the value now, and (when judged) the difference, its time and the tolerance
        (or the whole :attr:`text` of a problem that is not a difference)."""
        if self.text:
            return self.text
        if self.limit is None:
            return f"{self.what}: baseline {self.baseline!r}, now {self.value!r}"
        at = f" at t = {self.t_s:.2f} s" if self.t_s is not None else ""
        diff = _fmt(self.value - self.baseline, ".3g") if _finite(self.value, self.baseline) else "-"
        return (f"{self.what}: baseline {_fmt(self.baseline, '.7g')}, now {_fmt(self.value, '.7g')}{at} "
                f"(difference {diff}, tolerance {_fmt(self.limit, '.3g')})")


def _finite(*v) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in v)


def _ratio(diff: float, limit: float) -> float:
    if diff == 0:
        return 0.0
    return diff / limit if limit > 0 else math.inf


def compare_case(case: Case, base: dict, tol: Tolerances, base_trace) -> list[Moved]:
    """Every compared quantity of ``case`` against its baseline entry ``base``: status and verdict (equal or
    not), each metric within ``tol`` (a metric on one side only moves), and each trace channel's largest
    difference within its tolerance of the baseline's range.
    """
    out: list[Moved] = []
    for key in ("status", "verdict"):
        b, v = base.get(key, ""), getattr(case, key)
        out.append(Moved(key, b, v, None, 0.0 if b == v else math.inf))
    bm = base.get("metrics", {})
    for name in sorted(set(bm) | set(case.metrics)):
        b, v = bm.get(name), case.metrics.get(name)
        # compared as the baseline holds them: strict JSON writes every non-finite value as null (write_baseline)
        v = math.nan if v is not None and not math.isfinite(v) else v
        b = math.nan if b is None else b
        if name not in bm or name not in case.metrics:
            out.append(Moved(name, b if name in bm else "absent", v if name in case.metrics else "absent", None,
                             math.inf))
            continue
        t = tol.for_metric(name)
        limit = t.limit(b) if math.isfinite(b) else 0.0
        if math.isnan(b) and math.isnan(v):
            ratio = 0.0
        elif not (math.isfinite(b) and math.isfinite(v)):
            ratio = 0.0 if b == v else math.inf
        else:
            ratio = _ratio(abs(v - b), limit)
        out.append(Moved(name, b, v, limit, ratio))
    if base_trace is not None and case.trace is not None:
        import numpy as np

        from harness.judge.compare import worst_difference

        cur = case.trace
        if len(cur) != len(base_trace) or not np.allclose(cur.t_s.to_numpy(), base_trace.t_s.to_numpy()):
            out.append(Moved("trace:t_s", f"{len(base_trace)} samples", f"{len(cur)} samples", None, math.inf))
        else:
            for ch in TRACE_CHANNELS:
                if (ch in base_trace) != (ch in cur):  # a channel not compared is not a pass
                    out.append(Moved(f"trace:{ch}", "present" if ch in base_trace else "absent",
                                     "present" if ch in cur else "absent", None, math.inf))
                    continue
                if ch not in cur:
                    continue
                b, v = base_trace[ch].to_numpy(), cur[ch].to_numpy()
                i, d = worst_difference(b, v)
                span = float(np.nanmax(b) - np.nanmin(b)) if np.isfinite(b).any() else 0.0
                limit = tol.for_channel(ch).limit(span)
                out.append(Moved(f"trace:{ch}", float(b[i]), float(v[i]), limit, _ratio(d, limit),
                                 float(base_trace.t_s.iloc[i])))
    return out


@dataclass
class CaseResult:
    """A case compared with its baseline: every compared quantity, whether the baseline lacks it, its notes."""

    case: Case
    moved: list[Moved]
    missing_baseline: bool = False
    base_trace: Any = None
    notes: list[str] = field(default_factory=list)

    @property
    def failures(self) -> list[Moved]:
        """The quantities that moved beyond their tolerance."""
        return [m for m in self.moved if m.failed]

    @property
    def passed(self) -> bool:
        """Within tolerance: in the baseline and nothing moved beyond its tolerance."""
        return not self.missing_baseline and not self.failures

    @property
    def undetermined(self) -> bool:
        """Within tolerance, but the run's own verdict is ``undetermined``: skipped in JUnit."""
        return self.passed and self.case.verdict == UNDETERMINED

    @property
    def worst(self) -> Moved | None:
        """The judged quantity closest to (or furthest beyond) its tolerance, or None."""
        judged = [m for m in self.moved if m.limit is not None]
        return max(judged, key=lambda m: m.ratio) if judged else None


# -- reports ---------------------------------------------------------------------------------
def junit_xml(suite: str, results: list[CaseResult], version_diff: list[str], accept_versions: bool,
              baseline_versions: dict) -> bytes:
    """A JUnit XML report of a comparison: one test case per case, and one for the library versions."""
    n_fail = sum(not r.passed for r in results) + (1 if version_diff and not accept_versions else 0)
    n_skip = sum(r.undetermined for r in results)
    total = len(results) + 1
    seconds = sum(r.case.seconds for r in results)
    root = ET.Element("testsuites", name=f"harness regress {suite}", tests=str(total), failures=str(n_fail),
                      errors="0", skipped=str(n_skip), time=f"{seconds:.3f}")
    ts = ET.SubElement(root, "testsuite", name=suite, tests=str(total), failures=str(n_fail), errors="0",
                       skipped=str(n_skip), time=f"{seconds:.3f}")
    props = ET.SubElement(ts, "properties")
    for k, v in versions().items():
        ET.SubElement(props, "property", name=f"version.{k}", value=str(v))
    for k, v in baseline_versions.items():
        ET.SubElement(props, "property", name=f"baseline.version.{k}", value=str(v))
    tc = ET.SubElement(ts, "testcase", classname=f"{suite}.baseline", name="versions", time="0")
    if version_diff:
        text = "baseline written with other versions: " + "; ".join(version_diff)
        if accept_versions:
            ET.SubElement(tc, "system-out").text = text + " (accepted with --accept-versions)"
        else:
            ET.SubElement(tc, "failure", type="VersionMismatch", message=text).text = (
                text + "\nthe comparison below was made anyway; regenerate the baseline with --update-baseline "
                       "once the new versions' results are checked")
    for r in results:
        c = r.case
        tc = ET.SubElement(ts, "testcase", classname=f"{suite}.{c.entry}.{c.plant}", name=c.controller,
                           time=f"{c.seconds:.3f}")
        if r.missing_baseline:
            ET.SubElement(tc, "failure", type="MissingBaseline",
                          message=f"{c.id}: no baseline for this case").text = "write one with --update-baseline"
        elif r.failures:
            msgs = [m.message() for m in r.failures]
            ET.SubElement(tc, "failure", type="Regression",
                          message=f"{len(msgs)} moved: " + ", ".join(m.what for m in r.failures)).text = (
                "\n".join(msgs + r.notes))
        elif r.undetermined:
            ET.SubElement(tc, "skipped", message=_undetermined_message(c))
        worst = r.worst
        if worst is not None:
            ET.SubElement(tc, "system-out").text = (f"largest move relative to its tolerance: {worst.what} "
                                                    f"({_fmt(worst.ratio, '.3g')} of the tolerance)")
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def _undetermined_message(c: Case) -> str:
    return f"undetermined: {c.verdict_reason}" if c.verdict_reason else "undetermined"


def _overlay(r: CaseResult):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b, cur = r.base_trace, r.case.trace
    moved = {m.what.removeprefix("trace:") for m in r.failures if m.what.startswith("trace:")}
    fig, axes = plt.subplots(3, 2, figsize=(11, 6.5), sharex=True)
    for ax, ch in zip(axes.ravel(), TRACE_CHANNELS):
        if b is not None and ch in b:
            ax.plot(b.t_s, b[ch], color="k", lw=1.2, label="baseline")
        if cur is not None and ch in cur:
            ax.plot(cur.t_s, cur[ch], color="C3", lw=1.0, ls="--", label="current")
        ax.set_ylabel(f"{ch} [{UNITS[ch]}]", fontsize=8, color="C3" if ch in moved else "k")
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.suptitle(f"{r.case.id}: baseline and current (channels over tolerance in red)")
    fig.tight_layout()
    fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.0, 0.95), fontsize=8)
    return fig


#: the HTML page's "largest move / tolerance" column shows a move below this fraction of its tolerance as
#: ``< 0.01``: a rerun moves a metric by about 0.0005 of its tolerance (round-off, the compiled loop's
#: summation order), which on every row would hide the rows that did move
NOISE_RATIO = 0.01


def _largest_move(w: Moved | None) -> str:
    """The "largest move / tolerance" cell: the quantity and its ratio, noise below :data:`NOISE_RATIO` hidden."""
    if w is None:
        return "-"
    if w.ratio < NOISE_RATIO:
        return f"< {NOISE_RATIO:g}"
    return f"{w.what}: {_fmt(w.ratio, '.3g')}"


#: the quantities a case's "what moved" table shows unfolded, and the case table's "moved" cell names
SHOWN_MOVES, NAMED_MOVES = 10, 4


def _by_move(moved: list[Moved]) -> list[Moved]:
    """``moved`` furthest beyond its tolerance first (an exact-match quantity, no tolerance, first of all)."""
    return sorted(moved, key=lambda m: -(math.inf if m.limit is None else m.ratio))


def _moved_cell(moved: list[Moved]) -> str:
    """The case table's "moved" cell: how many moved, the furthest few by name."""
    if not moved:
        return ""
    names = [m.what for m in _by_move(moved)]
    more = f" and {len(names) - NAMED_MOVES} more" if len(names) > NAMED_MOVES else ""
    return f"{len(names)}: {', '.join(names[:NAMED_MOVES])}{more}"


def html_report(suite: str, results: list[CaseResult], version_diff: list[str], baseline: dict,
                progress: Callable[[int], object] | None = None) -> str:
    """The single-file HTML page of a comparison: what moved, per case, with the version differences;
    ``progress(1)`` after each overlay figure (:func:`overlays_to_draw` of them)."""
    n_fail = sum(not r.passed for r in results)
    n_und = sum(r.undetermined for r in results)
    body = [f"<h1>Regression: {esc(suite)}</h1>",
            f"<p class='{'fail' if n_fail or version_diff else 'pass'}'>{len(results) - n_fail} of {len(results)} "
            f"cases within tolerance; {n_fail} moved.</p>"]
    if n_und:
        body.append(f"<p class='undetermined'>{n_und} of the cases within tolerance are undetermined (their runs "
                    "could not be judged on every criterion: skipped in JUnit).</p>")
    if version_diff:
        body.append("<p class='warn'><b>Baseline written with other versions:</b> "
                    + esc("; ".join(version_diff)) + "</p>")
    bv = baseline.get("versions", {})
    body.append(f"<p>Baseline of {esc(baseline.get('created_utc', '?'))}, commit "
                f"<code>{esc(bv.get('git_commit', 'unrecorded'))}</code>; now commit "
                f"<code>{esc(versions().get('git_commit', 'unrecorded'))}</code>.</p>")
    rows, classes = [], []
    for r in results:
        w = r.worst
        result = "no baseline" if r.missing_baseline else (
            UNDETERMINED if r.undetermined else ("pass" if r.passed else "FAIL"))
        rows.append([r.case.entry, r.case.plant, r.case.controller, result,
                     _undetermined_message(r.case) if r.undetermined else _moved_cell(r.failures),
                     _largest_move(w)])
        classes.append(UNDETERMINED if r.undetermined else ("pass" if r.passed else "fail"))
    body.append("<h2>Cases</h2>")
    body.append(f"<p>The last column is the quantity that moved furthest relative to its tolerance (1 is the "
                f"tolerance); a move below {NOISE_RATIO:g} of its tolerance is shown as &lt; {NOISE_RATIO:g}: at "
                "that size it is round-off between reruns, not a change.</p>")
    body.append(table(["entry", "plant", "controller", "result", "moved: how many, the furthest (or why undetermined)",
                       "largest move / tolerance"], rows, classes))
    failed = [r for r in results if not r.passed]
    if failed:
        body.append("<h2>What moved</h2>")
    for r in failed:
        body.append(f"<h3>{esc(r.case.id)}</h3>" + "".join(f"<p>{esc(n)}</p>" for n in r.notes))
        if r.missing_baseline:
            body.append("<p>No baseline for this case.</p>")
            continue
        head = ["quantity", "baseline", "now", "tolerance", "difference / tolerance"]
        moved = [[m.what, _fmt(m.baseline, ".7g") if _finite(m.baseline) else m.baseline,
                  _fmt(m.value, ".7g") if _finite(m.value) else m.value,
                  "equal" if m.limit is None else _fmt(m.limit, ".3g"), _fmt(m.ratio, ".3g")]
                 for m in _by_move(r.failures)]
        body.append(table(head, moved[:SHOWN_MOVES]))
        if len(moved) > SHOWN_MOVES:  # the furthest moves first; the rest folded
            body.append(f"<details><summary>{len(moved) - SHOWN_MOVES} more that moved</summary>"
                        + table(head, moved[SHOWN_MOVES:]) + "</details>")
        if _has_overlay(r):
            body.append(img(figure_png(_overlay(r)), f"{r.case.id} overlay"))
            if progress is not None:
                progress(1)
    return page(f"Regression {suite}", body)


def _has_overlay(r: CaseResult) -> bool:
    """Whether :func:`html_report` draws an overlay of case ``r``: a moved case with a baseline and a trace."""
    return not r.passed and not r.missing_baseline and (r.case.trace is not None or r.base_trace is not None)


def overlays_to_draw(results: list[CaseResult]) -> int:
    """How many overlay figures :func:`html_report` draws."""
    return sum(_has_overlay(r) for r in results)


# -- command -----------------------------------------------------------------------------------
def _check_writable(out: Path, junit: Path) -> None:
    """The tool writes only into a report directory it made (or an empty one) and a JUnit file it wrote."""
    from harness.errors import UserError

    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / "regress.json").is_file())):
        raise UserError(f"--out {out}: exists and was not written by harness regress; refusing to overwrite it")
    if junit.exists():
        head = junit.read_bytes()[:300] if junit.is_file() else b""
        if b"harness regress" not in head:
            raise UserError(f"--junit {junit}: exists and was not written by harness regress; refusing to overwrite it")


def select(entries: list[Entry], only: list[str] | None, plant: str | None) -> list[tuple[Entry, str]]:
    """The (entry, plant) pairs to fly: the entries named by ``--only`` (all by default) on each of their
    plants, or on ``plant`` only; raises UserError for an unknown entry or an empty selection.
    """
    from harness.errors import UserError

    if only:
        unknown = sorted(set(only) - {e.name for e in entries})
        if unknown:
            raise UserError(f"--only {unknown[0]}: no such entry in the suite "
                            f"(entries: {', '.join(e.name for e in entries)})")
        entries = [e for e in entries if e.name in only]
    pairs = [(e, p) for e in entries for p in e.plants if plant is None or p == plant]
    if not pairs:
        raise UserError(f"--plant {plant}: no selected entry is flown on that plant")
    return pairs


def _compare(c: Case, baseline: dict, baseline_dir: Path, tol: Tolerances, vdiff: list[str]) -> CaseResult:
    """One flown case against ``baseline`` (read from ``baseline_dir``), with the notes its failures need."""
    base = baseline["cases"].get(c.id)
    if base is None:
        return CaseResult(c, [], missing_baseline=True)
    bt, trace_problem = None, ""
    if base.get("trace"):
        try:
            bt = baseline_trace(baseline_dir, base["trace"], c.controller)
        except BaselineTraceError as exc:
            trace_problem = str(exc)
    elif c.trace is not None:
        trace_problem = ("the baseline holds no trace of this case, so none was compared (regenerate the "
                         "baseline with --update-baseline)")
    moved = compare_case(c, base, tol, bt)
    if trace_problem:  # a trace not compared fails the case: a deleted file must not read as a pass
        moved.append(Moved("trace", "-", "-", None, math.inf, text=f"trace: {trace_problem}"))
    r = CaseResult(c, moved, base_trace=bt)
    if vdiff and r.failures:
        r.notes.append("note: the baseline was written with other versions: " + "; ".join(vdiff))
    if r.failures and base.get("scenario_sha256") not in (None, "", c.definition_sha256):
        r.notes.append("note: the scenario definition changed since the baseline was written")
    return r


def cmd_regress(args: argparse.Namespace) -> int:
    """``harness regress``: fly the suite, compare with the baseline (or rewrite it), write JUnit and HTML;
    returns the exit code.
    """
    from harness.progress import progress_bar

    suite, entries = load_suite(args.suite)
    pairs = select(entries, args.only, args.plant)
    if any(e.kind == "campaign" for e, _ in pairs):
        _run_campaign_api()  # fail now, before anything flies, if the campaign runner is missing
    from harness.run import check_critics

    for e, plant in pairs:  # every critic the suite's scenarios fly, before the first case flies
        if e.kind == "scenario":
            check_critics(e.scenario, plant)
    baseline_dir = Path(args.baseline)
    out = Path(args.out)
    junit = Path(args.junit) if args.junit else out.with_name(out.name + ".junit.xml")
    baseline = None
    if args.update_baseline:
        existing_baseline(baseline_dir)  # refuse a foreign directory before anything flies
        target = StagedOutput(baseline_dir)  # checked (ours, writable) and locked before anything flies
    else:
        baseline = read_baseline(baseline_dir)
        _check_writable(out, junit)
        target = StagedOutput(out)
        if baseline.get("decimate", suite.decimate) != suite.decimate:
            from harness.errors import UserError

            raise UserError(f"{baseline_dir}: baseline decimated by {baseline.get('decimate')}, the suite by "
                            f"{suite.decimate}; regenerate the baseline with --update-baseline")
    import tempfile

    _warn_final_window([e for e, _ in pairs])  # after every refusal, before the first case flies
    steps = sum(len(e.scenario.controllers) * int(round(e.scenario.duration_s / e.scenario.dt_s))
                for e, _ in pairs if e.kind == "scenario")
    flown: dict[int, list[Case]] = {}
    with tempfile.TemporaryDirectory(prefix="regress-") as work:
        with progress_bar(steps, f"regress {suite.name}") as bar:
            for i, (e, plant) in enumerate(pairs):
                if e.kind == "scenario":
                    flown[i] = fly_scenario(e, plant, suite.decimate, bar.update)
        for i, (e, plant) in enumerate(pairs):  # after the scenarios' bar, each campaign with its own bar of samples
            if e.kind == "campaign":
                flown[i] = fly_campaign(e, plant, Path(work), progress=True)
    cases = [c for i in range(len(pairs)) for c in flown[i]]
    if args.update_baseline:
        write_baseline(baseline_dir, suite, cases, replace_all=not (args.only or args.plant), target=target)
        for c in cases:
            print(f"{c.id:<50} {c.status:<8} {c.verdict or '-':<12} jperf {_fmt(c.metrics.get('jperf'))}"
                  + (f"  ({c.verdict_reason})" if c.verdict == UNDETERMINED and c.verdict_reason else ""))
        checked = ", ".join(f"{k} {versions().get(k)}" for k in CHECKED_VERSIONS)
        print(f"baseline: {baseline_dir}/ ({len(cases)} cases, versions {checked})")
        return 0
    now = versions()
    vdiff = version_differences(baseline, now)
    tol_of = {e.name: e.tolerances for e in entries}
    with progress_bar(len(cases), f"regress {suite.name}: comparing", unit="case") as bar:
        results = []
        for c in cases:
            results.append(_compare(c, baseline, baseline_dir, tol_of[c.entry], vdiff))
            bar.update(1)
    # a case in the baseline that is no longer flown (a controller or entry dropped) is a change too
    flown_ids, flown_pairs = {c.id for c in cases}, {(c.entry, c.plant) for c in cases}
    unfiltered = not (args.only or args.plant)
    for cid, base in sorted(baseline["cases"].items()):
        if cid not in flown_ids and ((base["entry"], base["plant"]) in flown_pairs or unfiltered):
            gone = Case(base["entry"], base["plant"], base["controller"], "not flown", "", {})
            results.append(CaseResult(gone, [Moved("case", "in the baseline", "not flown", None, math.inf)]))
    with atomic_dir(target) as tmp:
        with progress_bar(overlays_to_draw(results), f"regress {suite.name}: overlays", unit="plot") as bar:
            html = html_report(suite.name, results, vdiff, baseline, progress=bar.update)
        (tmp / "report.html").write_text(html)
        (tmp / "regress.json").write_text(json.dumps({
            "suite": suite.name, "versions": now, "baseline_versions": baseline.get("versions", {}),
            "version_differences": vdiff,
            "cases": {r.case.id: {"passed": r.passed, "missing_baseline": r.missing_baseline,
                                  "verdict": r.case.verdict, "verdict_reason": r.case.verdict_reason,
                                  "undetermined": r.undetermined,
                                  "moved": [m.message() for m in r.failures]} for r in results}},
            indent=1) + "\n")
    write_atomic(junit, junit_xml(suite.name, results, vdiff, args.accept_versions, baseline.get("versions", {})))
    for r in results:
        if not r.passed:
            print(f"FAIL {r.case.id}: " + ("no baseline" if r.missing_baseline
                                           else "; ".join([m.message() for m in r.failures] + r.notes)))
        elif r.undetermined:
            print(f"UNDETERMINED {r.case.id}: {r.case.verdict_reason or 'undetermined'} (within tolerance; skipped)")
    n_fail = sum(not r.passed for r in results)
    n_und = sum(r.undetermined for r in results)
    if vdiff:
        print(("accepted: " if args.accept_versions else "VERSION MISMATCH: ")
              + "baseline written with other versions: " + "; ".join(vdiff))
    print(f"{len(results) - n_fail} of {len(results)} cases within tolerance"
          + (f" ({n_und} of them undetermined, skipped in JUnit)" if n_und else "")
          + f"; report: {out}/report.html, junit: {junit}")
    return 1 if n_fail or (vdiff and not args.accept_versions) else 0


def _warn_final_window(entries: list[Entry]) -> None:
    """``warning: FILE: ...`` on stderr, once per scenario entry whose last event leaves no final window
    (:func:`harness.scenario.final_window_warning`); the suite still flies."""
    import sys

    from harness.scenario import final_window_warning

    seen: set[str] = set()
    for e in entries:
        if e.kind != "scenario" or e.name in seen:
            continue
        seen.add(e.name)
        text = final_window_warning(e.scenario)
        if text:
            print(f"warning: {e.path}: {text}", file=sys.stderr, flush=True)


def register_cli(sub) -> None:
    """Add the ``regress`` subcommand to the command line's subparsers."""
    p = sub.add_parser("regress", help="fly a regression suite and compare with a stored baseline "
                                       "(exit 1 on a regression)")
    p.add_argument("suite", help="suite YAML file (e.g. regression/nightly.yaml)")
    p.add_argument("--baseline", required=True, help="baseline directory (e.g. regression/baseline)")
    p.add_argument("--out", default="runs/regress", help="report directory (default runs/regress)")
    p.add_argument("--junit", help="JUnit XML report file (default <out>.junit.xml)")
    p.add_argument("--update-baseline", action="store_true",
                   help="write the baseline from this run instead of comparing (with its versions and commit)")
    p.add_argument("--plant", choices=plant_names(), help="only the cases on this plant")
    p.add_argument("--only", action="append", metavar="NAME", help="only this suite entry (repeatable)")
    p.add_argument("--accept-versions", action="store_true",
                   help="report a baseline of other jsbsim/numpy versions without failing on it")
    p.set_defaults(func=cmd_regress)
