"""Writing a scenario's results: summary.json, timeseries.csv and plots, all-or-nothing.

Everything is written into a staging directory that replaces the target only
when complete (:mod:`harness.report.output`: manifest, lock, atomic swap), so a crash,
a signal or a concurrent run never leaves half-written results or loses a user's file.
"""
from __future__ import annotations

import hashlib
import json
import math
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from aircraft_models.jit import kernel
from harness.plants import model_aircraft
from harness.provenance import versions, versions_once
from harness.report.output import StagedOutput, atomic_dir, strict_json
from harness.run import ScenarioOutcome

if TYPE_CHECKING:
    import pandas as pd

    from harness.report.plotter import Plotter

__all__ = ["CSV_DIGITS", "TIMESERIES_FORMATS", "fmt", "provenance", "read_timeseries", "summary", "timeseries",
           "write_result_files", "write_results", "write_timeseries"]


def fmt(v: float | None, spec: str = ".4g") -> str:
    """A number for a table, "-" for a missing or non-finite one."""
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def summary(outcome: ScenarioOutcome) -> dict:
    """The content of ``summary.json`` (without ``provenance``): scenario name and hash, plant, trim,
    desired point, and per controller its status, costs, the paper's Jperf, verdict (``pass``, ``fail`` or
    ``undetermined``), ``verdict_reason`` (why undetermined, or the first failing criterion; "" for a pass),
    failing criteria, metrics and evaluated criteria, then the library versions and the scenario's definition.

    Parameters
    ----------
    outcome : ScenarioOutcome
        What :func:`harness.run.run_scenario` returned.

    Returns
    -------
    dict
        Non-finite numbers of the runs as None (strict JSON).
    """
    from harness.judge.verdicts import failing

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
                "verdict_reason": r.verdict_reason,
                "failing_criteria": failing(r.criteria),
                "metrics": {k: _clean(v) for k, v in r.metrics.items()},
                "criteria": {k: {f: _clean(x) for f, x in e.items()} for k, e in r.criteria.items()},
                **r.analysis,  # margins (harness.analysis): strict JSON already
            } for r in outcome.runs
        },
        "versions": versions(),
        "scenario_definition": scenario_json,
    }


def timeseries(outcome: ScenarioOutcome) -> "pd.DataFrame":
    """Every run's logged channels and telemetry as one table, the runs one after another.

    Parameters
    ----------
    outcome : ScenarioOutcome
        What :func:`harness.run.run_scenario` returned.

    Returns
    -------
    pandas.DataFrame
        One row per controller and logged step: ``controller``, ``t_s``, the channels of
        :data:`harness.loop.simulate.CHANNELS` (physical display units) and the telemetry of the controller,
        the layer and the plant (NaN where a run does not log a column). A run that logged nothing (it
        failed before its first step) has no rows.
    """
    return _timeseries_table(outcome).to_pandas()  # the table the files hold (write_timeseries), exact


#: time-series file formats: ``csv`` (the default, every reader's) and ``parquet`` (smaller, exact, faster to read);
#: both written by pyarrow's C++ writers from the runs' arrays (issue 25: pandas' ``to_csv`` took 5 ms per simulated
#: second of a JSBSim run, more than the FDM; pyarrow's takes a tenth of that)
TIMESERIES_FORMATS = ("csv", "parquet")
#: significant digits of the CSV's numbers (Parquet keeps every bit)
CSV_DIGITS = 9


def write_results(outcome: ScenarioOutcome, out_dir: "Path | StagedOutput", plots: bool = True,
                  traces: bool = True, fmt: str = "csv", plotter: "Plotter | None" = None) -> Path:
    """Write a scenario's results as one result directory (:mod:`harness.report.output`): ``out_dir`` is a
    path, or a :class:`~harness.report.output.StagedOutput` opened (checked, locked) before the flight.

    Parameters
    ----------
    outcome : ScenarioOutcome
        What :func:`harness.run.run_scenario` returned.
    out_dir : Path or StagedOutput
        The result directory; an existing one is replaced only if the tool wrote it (OutputError otherwise).
    plots : bool
        Write the PNG figures (imports matplotlib).
    traces : bool
        Write the time series.
    fmt : str
        The time series' format, ``"csv"`` or ``"parquet"`` (:data:`TIMESERIES_FORMATS`).
    plotter : Plotter, optional
        A started :class:`~harness.report.plotter.Plotter`: the figures are drawn in it while the time series is
        written (the caller closes it).

    Returns
    -------
    Path
        The result directory.
    """
    with versions_once(), atomic_dir(out_dir) as tmp:  # the summary's versions are the manifest's
        write_result_files(outcome, tmp, plots=plots, traces=traces, fmt=fmt, plotter=plotter)
    return out_dir.out if isinstance(out_dir, StagedOutput) else Path(out_dir)


def write_result_files(outcome: ScenarioOutcome, directory: Path, plots: bool = True, traces: bool = True,
                       fmt: str = "csv", plotter: "Plotter | None" = None) -> None:
    """The files of one result into ``directory``, which the caller stages (strict JSON throughout);
    the time series as ``timeseries.csv`` or ``timeseries.parquet`` (``fmt``); the figures drawn by ``plotter``
    (a started :class:`~harness.report.plotter.Plotter`) while the time series is written, if given."""
    if fmt not in TIMESERIES_FORMATS:
        raise ValueError(f"time-series format {fmt!r}: one of {', '.join(TIMESERIES_FORMATS)}")
    directory.mkdir(parents=True, exist_ok=True)
    doc = summary(outcome)
    doc["provenance"] = provenance(outcome)
    (directory / "summary.json").write_text(strict_json(doc), encoding="utf-8")
    if plots and plotter is not None:
        plotter.draw(outcome, directory)
    if traces:
        write_timeseries(outcome, directory / f"timeseries.{fmt}", fmt)
    if plots and plotter is not None:
        plotter.wait()
    elif plots:
        from harness.report.plots import plot_outcome

        plot_outcome(outcome, directory)


def _timeseries_table(outcome: ScenarioOutcome, digits: int | None = None):
    """:func:`timeseries`'s table as a ``pyarrow.Table`` built from the runs' arrays (no DataFrame in between:
    the files are written from it directly); ``digits``: round every float to that many significant digits
    (what a CSV keeps), else exact."""
    import numpy as np
    import pyarrow as pa

    runs = [r for r in outcome.runs if len(r.t)]
    names = {"t_s": None}  # the columns in order of first appearance
    for r in runs:
        names.update(dict.fromkeys((*r.channels, *r.telemetry)))
    cols: dict[str, object] = {"controller": _repeated_strings([r.controller for r in runs],
                                                               [len(r.t) for r in runs])}
    for name in names:
        parts = [np.asarray(_column(r, name), dtype=float) for r in runs]
        x = np.concatenate(parts) if parts else np.zeros(0)
        if digits is not None:
            x = _significant(x, digits)
        cols[name] = _float_array(x)
    return pa.table(cols)


def _float_array(x):
    """``x`` as a pyarrow float64 array on its own memory, NaN as null (an empty CSV cell, as pandas wrote it),
    built from its buffers: ``pa.array`` imports pandas (0.3-0.5 s of a run that needs none)."""
    import numpy as np
    import pyarrow as pa

    x = np.ascontiguousarray(x, dtype=np.float64)
    nan = np.isnan(x)
    valid = pa.py_buffer(np.packbits(~nan, bitorder="little")) if nan.any() else None
    return pa.Array.from_buffers(pa.float64(), len(x), [valid, pa.py_buffer(x)])


def _repeated_strings(names: list[str], counts: list[int]):
    """``names[i]`` ``counts[i]`` times each, as a pyarrow string array built from its buffers: pyarrow's
    conversion imports pandas (:func:`_float_array`)."""
    import numpy as np
    import pyarrow as pa

    encoded = [n.encode() for n in names]
    data = b"".join(e * c for e, c in zip(encoded, counts))
    if len(data) >= 2 ** 31:  # beyond int32 offsets: the plain conversion
        return pa.array([n for n, c in zip(names, counts) for _ in range(c)], pa.string())
    lengths = np.repeat(np.array([len(e) for e in encoded], dtype=np.int32), counts)
    offsets = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=offsets[1:])
    return pa.StringArray.from_buffers(len(lengths), pa.py_buffer(offsets), pa.py_buffer(data))


def _column(r, name: str):
    """Run ``r``'s column ``name`` (NaN throughout where it logs none)."""
    import numpy as np

    if name == "t_s":
        return r.t
    col = r.channels.get(name)
    if col is None:
        col = r.telemetry.get(name)
    return np.full(len(r.t), np.nan) if col is None else col


def _significant(x, digits: int):
    """``x`` rounded to ``digits`` significant digits, each value the double nearest its decimal, so the
    writer's shortest round-trip text has at most ``digits`` digits (non-finite values and 0 kept): numpy's
    log10, then one compiled pass (:func:`_significant_kernel`; the whole in numpy took 0.18 s of a 900 s
    JSBSim run's CSV, this 0.06 s)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        lg = np.log10(np.abs(x))  # numpy's, as the decimals to keep have always been counted
    out = np.empty_like(x)
    _significant_kernel(x, lg, float(digits), _powers_of_ten(), out)
    return out


@lru_cache(maxsize=1)
def _powers_of_ten():
    """10.0 ** 0..308 as numpy's power gives them."""
    return np.power(10.0, np.arange(309.0))


@kernel
def _significant_kernel(x, lg, digits, p10, out):
    """``out[i]``: ``x[i]`` rounded as :func:`_significant` says, from ``lg[i] = log10(|x[i]|)``: an integer
    divided (or multiplied) by an exact power of ten, correctly rounded, so the nearest double."""
    for i in range(x.size):
        v = x[i]
        a = abs(v)
        if not (np.isfinite(a) and a > 0.0):
            out[i] = v
            continue
        k = (digits - 1.0) - np.floor(lg[i])  # decimals to keep
        if k >= 0.0:
            up = p10[int(min(k, 308.0))]
            y = np.rint(v * up) / up
        else:
            down = p10[int(min(-k, 308.0))]
            y = np.rint(v / down) * down
        out[i] = y if np.isfinite(y) else v


def write_timeseries(outcome: ScenarioOutcome, path: Path, fmt: str = "csv") -> Path:
    """The table :func:`timeseries` gives, written to ``path`` as CSV (:data:`CSV_DIGITS` significant digits,
    empty cells where a run logs no value) or Parquet (exact).

    Parameters
    ----------
    outcome : ScenarioOutcome
        What :func:`harness.run.run_scenario` returned.
    path : Path
        The file to write.
    fmt : str
        ``"csv"`` or ``"parquet"`` (:data:`TIMESERIES_FORMATS`).

    Returns
    -------
    Path
        ``path``.
    """
    if fmt not in TIMESERIES_FORMATS:
        raise ValueError(f"time-series format {fmt!r}: one of {', '.join(TIMESERIES_FORMATS)}")
    if fmt == "parquet":
        import pyarrow.parquet as pq

        pq.write_table(_timeseries_table(outcome), path)
    else:
        _write_csv(_timeseries_table(outcome, CSV_DIGITS), Path(path))
    return Path(path)


#: rows of the time series pyarrow's CSV writer formats at a time at most in :func:`_write_csv`
CSV_CHUNK_ROWS = 1 << 16


def _write_csv(table, path: Path) -> None:
    """``table`` as CSV: pyarrow's writer on chunks of the rows (halves, at most :data:`CSV_CHUNK_ROWS` each), two
    formatted at once on two cores (it releases the GIL: 0.40 to 0.24 s wall for a 900 s run), written in order,
    the header with the first; the same bytes as one pass, at most three chunks' text held."""
    import io
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    import pyarrow.csv as pcsv

    from harness.report.plotter import cpus

    rows = min(CSV_CHUNK_ROWS, max(1, -(-table.num_rows // 2)))

    def text(start: int, header: bool) -> bytes:
        buf = io.BytesIO()
        pcsv.write_csv(table.slice(start, rows), buf,
                       pcsv.WriteOptions(batch_size=1 << 14, include_header=header))
        return buf.getvalue()

    starts = range(0, max(table.num_rows, 1), rows)
    with open(path, "wb") as f, ThreadPoolExecutor(min(2, cpus())) as pool:
        pending: deque = deque()
        for start in starts:
            pending.append(pool.submit(text, start, start == 0))
            if len(pending) > 2:
                f.write(pending.popleft().result())
        while pending:
            f.write(pending.popleft().result())


def read_timeseries(directory: Path):
    """The time series of a result directory, whichever format it was written in.

    Parameters
    ----------
    directory : Path
        A result directory (``harness run --out``, :func:`write_results`).

    Returns
    -------
    pandas.DataFrame
        The table :func:`timeseries` wrote (``timeseries.parquet`` if present, else ``timeseries.csv``).
    """
    import pandas as pd

    directory = Path(directory)
    if (directory / "timeseries.parquet").exists():
        return pd.read_parquet(directory / "timeseries.parquet")
    return pd.read_csv(directory / "timeseries.csv")


def provenance(outcome: ScenarioOutcome) -> dict:
    """Which trained artifact (file and sha256) each controller used; {} entries for the ones that use none."""
    from aircraft_models.aircraft import load_aircraft
    from controllers import registry
    from controllers.snac import critic_provenance

    sc = outcome.scenario
    out: dict[str, dict] = {}
    for r in outcome.runs:
        entry: dict = {}
        if registry.uses_critic(r.controller):
            model = model_aircraft(sc, r.plant)
            entry["critic"] = critic_provenance(load_aircraft(model))
        out[r.controller] = entry
    return {"controllers": out}
