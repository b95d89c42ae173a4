"""Writing a scenario's results: summary.json, timeseries.csv and plots, all-or-nothing.

Everything is written into a temporary sibling directory that replaces the target
in one rename, so a crash never leaves half-written results.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import tempfile
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Iterator

import pandas as pd

from .run import ScenarioOutcome


def versions() -> dict[str, str]:
    """Library versions and the project's git commit, recorded with every result."""
    out = {"python": platform.python_version()}
    for pkg in ("snac-ndi-harness", "numpy", "scipy", "pandas", "torch", "jsbsim", "pydantic"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                                text=True, timeout=5)
        if commit.returncode == 0:
            out["git_commit"] = commit.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def fmt(v: float | None, spec: str = ".4g") -> str:
    """A number for a table, "-" for a missing or non-finite one."""
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def summary(outcome: ScenarioOutcome) -> dict:
    from .verdicts import failing

    sc = outcome.scenario
    scenario_json = sc.model_dump(mode="json")
    return {
        "scenario": sc.name,
        "plant": outcome.runs[0].plant if outcome.runs else sc.plant,
        "scenario_sha256": hashlib.sha256(json.dumps(scenario_json, sort_keys=True).encode()).hexdigest(),
        "trim": outcome.plant_trim.as_dict(),
        "desired": outcome.desired.as_dict(),
        "controllers": {
            r.controller: {
                "status": r.status, "reason": r.reason, "t_end_s": r.t_end,
                **{k: _clean(v) for k, v in r.info.items()},
                "paper_jperf": sc.paper(r.controller, r.plant)[0],
                "verdict": r.verdict,
                "failing_criteria": failing(r.criteria),
                "metrics": {k: _clean(v) for k, v in r.metrics.items()},
                "criteria": {k: {f: _clean(x) for f, x in e.items()} for k, e in r.criteria.items()},
            } for r in outcome.runs
        },
        "versions": versions(),
        "scenario_definition": scenario_json,
    }


def timeseries(outcome: ScenarioOutcome) -> pd.DataFrame:
    frames = []
    for r in outcome.runs:
        if len(r.t) == 0:
            continue
        df = pd.DataFrame({"t_s": r.t, **r.channels, **r.telemetry})
        df.insert(0, "controller", r.controller)
        frames.append(df)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame({"controller": [], "t_s": []})


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary sibling file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; an artifact is meant to be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def atomic_dir(out_dir: Path) -> Iterator[Path]:
    """Yield a fresh sibling of ``out_dir`` to write into; on success it replaces ``out_dir`` in one
    rename, on any error it is removed and ``out_dir`` is left as it was."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    tmp.chmod(0o755)  # mkdtemp's 0700 would survive the rename
    try:
        yield tmp
        if out_dir.exists():
            old = out_dir.with_name(f".{out_dir.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(out_dir, old)
            os.replace(tmp, out_dir)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_results(outcome: ScenarioOutcome, out_dir: Path, plots: bool = True, traces: bool = True) -> Path:
    with atomic_dir(out_dir) as tmp:
        (tmp / "summary.json").write_text(json.dumps(summary(outcome), indent=2) + "\n")
        if traces:
            timeseries(outcome).to_csv(tmp / "timeseries.csv", index=False, float_format="%.9g")
        if plots:
            from .plots import plot_outcome

            plot_outcome(outcome, tmp)
    return Path(out_dir)
