"""The tables and helpers of the Python API that the modules of the data flow do not already offer.

Everything here is reached from ``import harness`` (``harness.verdicts(outcome)``...), next to the
functions re-exported from the modules that own them (:mod:`harness` lists both; docs/api.md shows
them in use). These are thin: a table is read from what :func:`harness.run.run_scenario` filled in
(or from the ``summary.json`` that :func:`harness.report.results.write_results` wrote), never
computed again.
"""
from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from harness.judge.verdicts import STATUS, failing
from harness.scenario import Scenario, parse_scenario, shipped_scenarios_dir

if TYPE_CHECKING:
    import pandas as pd

    from harness.run import ScenarioOutcome

__all__ = ["VERDICT_COLUMNS", "campaign_results", "metrics", "overview", "save_scenario", "scenario_with",
           "shipped_scenarios", "verdicts"]

#: the columns of :func:`verdicts`, in order
VERDICT_COLUMNS = ("controller", "criterion", "value", "min", "max", "passed", "margin", "source", "loosened",
                   "note", "reason", "verdict_reason")


def shipped_scenarios() -> list[str]:
    """The names of the scenarios shipped with the package (the paper's cases), sorted.

    Returns
    -------
    list of str
        Names :func:`harness.load_scenario` accepts from any directory (``"engine_fail"``...).
    """
    return sorted(p.stem for p in shipped_scenarios_dir().glob("*.yaml"))


def scenario_with(sc: Scenario, **changes: Any) -> Scenario:
    """A copy of ``sc`` with top-level fields replaced, validated by the scenario schema.

    Unlike ``sc.model_copy(update=...)``, which pydantic does not validate, a change the schema
    refuses (an unknown field, ``duration_s`` shorter than a failure's onset...) raises
    :class:`~harness.scenario.ScenarioError` naming the field. When ``controllers`` changes and
    ``paper_jperf`` / ``paper_notes`` do not, their entries for controllers no longer flown are dropped
    (the schema refuses entries for controllers not flown).

    Parameters
    ----------
    sc : Scenario
        The scenario to start from; it is not modified (scenarios are frozen).
    **changes
        Field name to new value, as in the YAML: plain data (``trim={"airspeed_fps": 150,
        "altitude_ft": 1000}``) or schema objects (``trim=sc.trim.model_copy(...)``). A nested field is
        replaced whole.

    Returns
    -------
    Scenario
        The validated copy.
    """
    from pydantic_core import to_jsonable_python

    raw = sc.model_dump(mode="json")
    raw.update(to_jsonable_python(changes))
    if "controllers" in changes and isinstance(raw.get("controllers"), list):
        for key in ("paper_jperf", "paper_notes"):
            if key not in changes:
                raw[key] = {c: v for c, v in raw[key].items() if c in raw["controllers"]}
    return parse_scenario(raw, f"{sc.name} with {', '.join(changes) or 'no changes'}")


def save_scenario(sc: Scenario, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write ``sc`` as a scenario file that :func:`harness.load_scenario` (and ``harness run``) reads back
    to an equal scenario, every field spelled out.

    Parameters
    ----------
    sc : Scenario
        The scenario to write.
    path : str or Path
        The file to write (YAML).
    overwrite : bool
        Replace an existing file; by default an existing file is refused (FileExistsError), so no
        file of the user's is lost.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    text = f"# written by harness.save_scenario\n{yaml.safe_dump(sc.model_dump(mode='json'), sort_keys=False)}"
    with open(path, "w" if overwrite else "x", encoding="utf-8") as f:
        f.write(text)
    return path


def _controllers(source: ScenarioOutcome | str | Path) -> dict[str, dict]:
    """Per controller, its entry as in ``summary.json`` (status, reason, t_end_s, the info values,
    paper_jperf, verdict, verdict_reason, failing_criteria, metrics, criteria, the analysis: margins...) and its
    plant: from a scenario outcome, or from a result directory (or its ``summary.json``)."""
    if isinstance(source, (str, Path)):
        p = Path(source)
        if p.is_dir():
            p = p / "summary.json"
        doc = json.loads(p.read_text(encoding="utf-8"))
        # a summary.json written before verdict_reason existed: "" (its verdict is pass or fail)
        return {name: {**entry, "plant": doc.get("plant"), "verdict_reason": entry.get("verdict_reason") or ""}
                for name, entry in doc["controllers"].items()}
    sc = source.scenario
    return {r.controller: {"plant": r.plant, "status": r.status, "reason": r.reason, "t_end_s": r.t_end, **r.info,
                           "paper_jperf": sc.paper(r.controller, r.plant)[0], "verdict": r.verdict,
                           "verdict_reason": r.verdict_reason, "failing_criteria": failing(r.criteria),
                           "metrics": r.metrics, "criteria": r.criteria, **r.analysis}
            for r in source.runs}


def _number(v: object) -> float:
    """A metric value as a float, NaN for a missing one (``summary.json`` writes a non-finite one as null)."""
    return math.nan if v is None else float(v)  # type: ignore[arg-type]


def verdicts(source: ScenarioOutcome | str | Path) -> pd.DataFrame:
    """The evaluated acceptance criteria (harness/judge/verdicts.py) of every run, one row per controller
    and criterion, in reporting order.

    Parameters
    ----------
    source : ScenarioOutcome, or str or Path
        What :func:`harness.run_scenario` returned, or a result directory written by
        :func:`harness.write_results` / ``harness run`` (or its ``summary.json``).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`VERDICT_COLUMNS`: ``criterion`` is the metric's name (``status`` first: the run's
        status, its ``value`` a string, ``ok`` required); ``value`` the measured value (NaN: undefined,
        e.g. never settled); ``min`` / ``max`` the limit (NaN: no bound); ``passed`` True, False, or
        missing for a criterion not judged on this run (waived, undetermined, not defined in
        turbulence: ``note`` says which); ``margin`` in the metric's units, positive when met;
        ``source`` ``default`` or ``scenario``; ``loosened`` whether the scenario loosened a default
        (missing when it did not replace one); ``reason`` why this limit; ``verdict_reason`` the run's
        (the same on each of its rows): why it is undetermined, or its first failing criterion, "" for a
        pass. A run with no final window has a ``final_window`` row (``passed`` missing, its ``note``).
    """
    import pandas as pd

    rows = []
    for name, entry in _controllers(source).items():
        for crit, e in entry["criteria"].items():
            limit = e.get("limit") if isinstance(e.get("limit"), Mapping) else {}
            value = e.get("value") if crit == STATUS else _number(e.get("value"))
            rows.append({"controller": name, "criterion": crit, "value": value,
                         "min": _number(limit.get("min")), "max": _number(limit.get("max")),
                         "passed": e.get("passed"), "margin": _number(e.get("margin")), "source": e.get("source"),
                         "loosened": e.get("loosened"), "note": e.get("note", ""), "reason": e.get("reason", ""),
                         "verdict_reason": entry.get("verdict_reason", "")})
    df = pd.DataFrame(rows, columns=list(VERDICT_COLUMNS))
    df["passed"] = df["passed"].astype("boolean")
    df["loosened"] = df["loosened"].astype("boolean")
    return df


def metrics(source: ScenarioOutcome | str | Path) -> pd.DataFrame:
    """Every metric of every run (harness/judge/metrics.py; each name ends in its unit), one row per
    controller.

    Parameters
    ----------
    source : ScenarioOutcome, or str or Path
        What :func:`harness.run_scenario` returned, or a result directory (or its ``summary.json``).

    Returns
    -------
    pandas.DataFrame
        A ``controller`` column, then one column per metric, sorted by name; NaN where a run does not
        have the metric (no commanded step, no bias corrector...) or its value is undefined.
    """
    import pandas as pd

    runs = _controllers(source)
    names = sorted({m for e in runs.values() for m in e["metrics"]})
    return pd.DataFrame([{"controller": c, **{m: _number(e["metrics"].get(m)) for m in names}}
                         for c, e in runs.items()], columns=["controller", *names])


def overview(source: ScenarioOutcome | str | Path) -> pd.DataFrame:
    """One row per run: how it ended, its verdict and its cost; what ``harness run`` prints as a table.

    Parameters
    ----------
    source : ScenarioOutcome, or str or Path
        What :func:`harness.run_scenario` returned, or a result directory (or its ``summary.json``).

    Returns
    -------
    pandas.DataFrame
        Columns ``controller``, ``plant``, ``status`` (``ok``, ``diverged`` or ``failed``), ``verdict``
        (``pass``, ``fail`` or ``undetermined``), ``verdict_reason`` (why undetermined, or the first failing
        criterion; "" for a pass), ``failing_criteria`` (comma-separated, in reporting order), ``jperf``
        (Eq. 42), ``paper_jperf`` (the paper's, on the analytic plant, else NaN), ``t_end_s``,
        ``reason``, then the run's other scores (``j_normalised`` (Eq. 13), ``jperf_tracking``,
        ``final_U_error_fps``, ``final_theta_error_deg``...; NaN where undefined).
    """
    import pandas as pd

    head = ["controller", "plant", "status", "verdict", "verdict_reason", "failing_criteria", "jperf", "paper_jperf",
            "t_end_s", "reason"]
    rows = []
    for c, e in _controllers(source).items():
        # the nested analysis (margins per break point: harness.analysis) is summary.json's, not a score
        row = {k: v for k, v in e.items() if k not in ("metrics", "criteria") and not isinstance(v, dict)}
        row.update(controller=c, failing_criteria=", ".join(e["failing_criteria"]),
                   jperf=_number(e.get("jperf")), paper_jperf=_number(e.get("paper_jperf")))
        rows.append(row)
    extra = sorted({k for r in rows for k in r} - set(head))
    df = pd.DataFrame(rows, columns=head + extra)
    for k in extra:
        if all(r.get(k) is None or isinstance(r.get(k), (int, float)) for r in rows):
            df[k] = df[k].astype(float)
    return df


def campaign_results(directory: str | Path) -> pd.DataFrame:
    """The results table of a campaign directory that :func:`harness.run_campaign` (or ``harness campaign``)
    wrote: the same table ``run_campaign`` returned.

    Parameters
    ----------
    directory : str or Path
        The campaign's output directory (its ``--out``).

    Returns
    -------
    pandas.DataFrame
        One row per sample and controller: ``sample``, ``seed``, the dispersed and grid values by dotted
        path, ``controller``, ``plant``, ``status``, ``reason``, ``verdict``, ``verdict_reason`` (absent from a
        table written before it existed), ``jperf``, ``j_normalised``,
        ``t_end_s``, the final errors, ``metrics.NAME`` and ``criteria.NAME.passed`` columns, ``wall_s``.
        :func:`harness.pass_rates` summarises it per controller.
    """
    import pandas as pd

    path = Path(directory) / "results.parquet"
    if not path.is_file():
        raise FileNotFoundError(f"{directory}: no results.parquet (not a campaign directory, or the campaign "
                                "has not finished once)")
    return pd.read_parquet(path)
