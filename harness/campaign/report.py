"""A campaign's report: ``report.html`` (one file, figures embedded) and ``report.md`` (figures beside it,
in ``figures/``), both read from the results table only.

The report opens with what an engineer asks first: the pass rate per controller; then where it fails, as a
map of the run's margin over the two dispersed parameters that matter most, failing samples marked, and the
criteria that fail ("62 of 200 (31%)"); then the worst samples with the commands that fly them again. Every
parameter, the campaign's dispersions and the full metric table, grouped, come folded below. Axes and
columns name a dispersed field by its own label and unit, read from the scenario schema
(:func:`field_label`), and a metric by its name with the unit its suffix gives (:data:`UNIT_SUFFIXES`).

The margin of a run is its robustness (:func:`harness.falsify.objective.robustness`): its smallest
criterion margin over the size of the limit (0.3: 30% of the limit left; below 0: failing), -1 for a run
that did not end ok or failed a criterion without a continuous margin. A parameter matters by how much of
the ordering of the margin it explains: :func:`influence`, eta^2 of the margin's ranks between the
parameter's bins (quintiles, or its values when it takes a few), 0 for none, 1 when the parameter alone
orders the margin; the largest of the controllers' counts.

A run passes when its verdict is ``pass``; on a branch without verdicts (an empty ``verdict``) a run
counts as passing when its status is ``ok``, and the report says so. A run whose verdict is
``undetermined`` (no criterion failed, but one could not be judged: no final window, a step watched
too briefly) is not a pass: its count and rate, with their Wilson interval, stand in a column of their
own beside the pass rate, and its ``verdict_reason`` is shown among the worst samples. A results table
written before ``verdict_reason`` existed (no such column) still reads.
"""
from __future__ import annotations

import html
import io
import math
import re
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args, get_origin

import numpy as np
import pandas as pd

from harness.falsify.objective import PENALTY, UNMEASURED
from harness.report.plots import TELEMETRY_LABELS
from harness.report.results import fmt as _fmt

__all__ = ["METRIC_GROUPS", "MAP_ROWS", "UNIT_SUFFIXES", "Z95", "criteria_columns", "criteria_summary",
           "failing", "field_label", "html_page", "influence", "judged", "margins", "markdown", "metric_columns",
           "metric_groups", "metric_summary", "metric_unit", "pass_rates", "pass_table", "passed", "refly_command",
           "undetermined", "wilson", "worst", "write_report"]

Z95 = 1.959963984540054
#: the unit a name's suffix gives, longest suffix first (metric names end in their unit, harness/judge/metrics.py;
#: so do the scenario's physical fields: ``U_fps``, ``after_s``)
UNIT_SUFFIXES: dict[str, str] = {
    "rad_s": "rad/s", "fps2": "ft/s^2", "dps2": "deg/s^2", "fraction": "fraction of the run", "count": "count",
    "fps": "ft/s", "dps": "deg/s", "deg": "deg", "pct": "%", "lbf": "lbf", "db": "dB", "hz": "Hz", "ft": "ft",
    "nd": "-", "bool": "1 = yes", "g": "g", "s": "s",
}
#: the metric table's groups: (title, name prefixes); a metric matching none is under "other"
METRIC_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("costs", ("jperf", "j_normalised", "j_eq13")),
    ("step responses", ("rise_time_", "settling_time_", "settling_observed_", "overshoot_", "steady_state_error_")),
    ("final window: tracking", ("final_window_", "duration_for_final_window", "final_swing_", "mean_error_",
                                "tracking_offset_", "rms_error_", "gust_rms_")),
    ("oscillation and limit cycles", ("oscillation_", "limit_cycle_")),
    ("actuators", ("elevator_", "peak_elevator_", "thrust_")),
    ("loads and envelope", ("max_load_", "min_load_", "min_airspeed_", "peak_abs_", "peak_alpha_")),
    ("stability margins", ("margin_",)),
    ("handling qualities", ("handling_",)),
    ("controller internals", ("gain_", "abc_")),
)
#: runs per controller the map and :func:`influence` read at most (a random subset, said in the report): a
#: million points draw as one blot and take minutes to rank
MAP_ROWS = 20_000
#: the map's colour scale ends at these normalised margins (a margin is at most 1: a metric at 0 under a max)
MARGIN_LOW, MARGIN_HIGH = -3.0, 1.0


def metric_unit(name: str) -> str:
    """The unit a metric's (or field's) name ends in: ``settling_time_U_s`` -> "s"; "" when none."""
    low = name.lower()
    for suffix, unit in UNIT_SUFFIXES.items():
        if low.endswith("_" + suffix):
            return unit
    return ""


def _models(tp: object) -> list[Any]:
    """The pydantic models an annotation holds (``list[X]``, ``dict[str, X]``, ``X | None``, a tagged union)."""
    from pydantic import BaseModel

    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [tp]
    return [m for a in get_args(tp) for m in _models(a)]


def _container(tp: object) -> type | None:
    """``list`` or ``dict`` when the annotation is one (through ``X | None`` and ``Annotated``), else None."""
    origin = get_origin(tp)
    if origin in (list, dict):
        return origin
    for a in get_args(tp):
        if (c := _container(a)) is not None:
            return c
    return None


def _item_context(field: str, index: str, item: Any) -> str:
    """How a list entry is named in a label: "thrust_scale failure", "command 2 (U)", "Q sensor"."""
    item = item if isinstance(item, Mapping) else {}
    if field == "failures" and "kind" in item:
        return f"{item['kind']} failure"
    if field == "commands":
        return f"command {int(index) + 1}" + (f" ({item['channel']})" if "channel" in item else "")
    if field == "sensors" and "signal" in item:
        return f"{item['signal']} sensor"
    return f"{field.rstrip('s')} {int(index) + 1}" if index.isdigit() else f"{field} {index}"


def _signal_unit(context_item: Mapping) -> str:
    """The unit of the signal a list entry is about: a sensor's signal, a command's channel."""
    from harness.loop.sensors import SIGNALS

    signal = context_item.get("signal", context_item.get("channel"))
    return SIGNALS[signal][0] if signal in SIGNALS else ""


def field_label(base: Mapping | None, path: str) -> tuple[str, str, str]:
    """A dispersed field's (label, unit, description), read from the scenario schema: ``failures.0.factor``
    of a base whose first failure is a thrust_scale -> ("thrust_scale failure: factor", "x healthy",
    "multiplies the healthy value").

    The schema's description names the field and its unit ("onset time, s"; "white-noise standard
    deviation, signal units", the signal's; "step size: ft/s for U, deg for theta", the command's channel's),
    else the field's name its unit (``U_fps``: U, ft/s). A path the schema does not know is its own label.
    """
    from harness.scenario import Scenario

    parts, node = path.split("."), base or {}
    item: Mapping = {}
    model: Any = Scenario
    context: list[str] = []
    i = 0
    while i < len(parts):
        part = parts[i]
        fields = getattr(model, "model_fields", {})
        if part not in fields:
            return path, "", ""
        info = fields[part]
        child = node.get(part) if isinstance(node, Mapping) else None
        if i == len(parts) - 1:
            return _leaf_label(context, part, info.description or "", item)
        kind = _container(info.annotation)
        if kind is not None and i + 1 < len(parts):
            key = parts[i + 1]
            if kind is list:
                entry = child[int(key)] if isinstance(child, list) and key.isdigit() and int(key) < len(child) else {}
            else:
                entry = child.get(key, {}) if isinstance(child, Mapping) else {}
            item = entry if isinstance(entry, Mapping) else {}
            context.append(_item_context(part, key, item) if kind is list else f"{part.replace('_', ' ')} {key}")
            candidates = _models(info.annotation)
            # a tagged union: the base's entry says which member (a failure's kind)
            tagged = [m for m in candidates if "kind" in m.model_fields and item.get("kind") in
                      get_args(m.model_fields["kind"].annotation)]
            model = (tagged or candidates or [None])[0]
            node, i = entry, i + 2
            continue
        candidates = _models(info.annotation)
        if not candidates:
            return path, "", ""
        context.append(part.replace("_", " "))
        model, node, i = candidates[0], child if isinstance(child, Mapping) else {}, i + 1
    return path, "", ""


def _leaf_label(context: list[str], name: str, description: str, item: Mapping) -> tuple[str, str, str]:
    what, unit = "", ""
    head, sep, tail = description.partition(", ")
    if ":" in head and " for " in description:  # "step size: ft/s for U, deg for theta": the channel's
        what, unit = head.split(":", 1)[0], _signal_unit(item)
    elif sep:
        first = tail.split(" ", 1)[0].rstrip(",")
        if tail.startswith("signal units"):
            what, unit = head, _signal_unit(item)
        elif first in set(UNIT_SUFFIXES.values()) | {"ft/s^2", "deg/s^2"}:
            what, unit = head, first
    if not what:
        unit = metric_unit(name)
        what = re.sub(r"_(" + "|".join(map(re.escape, UNIT_SUFFIXES)) + r")$", "", name) if unit else name
        if not unit and description.startswith("multiplies"):
            unit = "\u00d7 healthy" if "healthy" in description else "\u00d7"
        if not unit and name in TELEMETRY_LABELS:  # a gain: its unit as the controllers log it
            unit = TELEMETRY_LABELS[name][1]
    label = f"{' '.join(context)}: {what}" if context else what
    return label, unit, description


def _axis_label(base: Mapping | None, path: str, width: int = 40) -> str:
    label, unit, _ = field_label(base, path)
    return textwrap.fill(f"{label} [{unit}]" if unit else label, width)


def wilson(passed: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95% by default); (nan, nan) for n = 0."""
    if n == 0:
        return math.nan, math.nan
    p = passed / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (0.0 if passed == 0 else max(0.0, centre - half)), (1.0 if passed == n else min(1.0, centre + half))


def judged(df: pd.DataFrame) -> bool:
    """Whether every row of the results table has a verdict."""
    return bool(len(df)) and "verdict" in df and bool((df["verdict"].fillna("") != "").all())


def undetermined(df: pd.DataFrame) -> pd.Series:
    """Per row, whether the run's verdict is ``undetermined`` (never for a table without verdicts)."""
    if not judged(df):
        return pd.Series(False, index=df.index)
    return df["verdict"] == "undetermined"


def passed(df: pd.DataFrame) -> pd.Series:
    """Per row, whether the run passed: verdict ``pass``, or status ``ok`` for a table without verdicts."""
    if judged(df):
        return df["verdict"] == "pass"
    return df["status"] == "ok"


def pass_rates(df: pd.DataFrame) -> pd.DataFrame:
    """Per controller, how many samples passed (verdict ``pass``, or status ``ok`` for a table without
    verdicts) and the Wilson 95% interval of the rate.

    Parameters
    ----------
    df : pandas.DataFrame
        A campaign's results table (:func:`harness.campaign.runner.run_campaign`).

    Returns
    -------
    pandas.DataFrame
        One row per controller: ``controller``, ``samples``, ``passed``, ``pass_rate``, ``ci_low``,
        ``ci_high``, ``failed_to_fly`` (rows with status ``failed``), then ``undetermined`` (rows whose
        verdict is ``undetermined``: not passes), ``undetermined_rate`` and its Wilson interval
        ``undetermined_ci_low``, ``undetermined_ci_high``.
    """
    ok, und = passed(df), undetermined(df)
    rows = []
    for ctrl, g in df.groupby("controller", sort=False):
        n, x, u = len(g), int(ok[g.index].sum()), int(und[g.index].sum())
        lo, hi = wilson(x, n)
        ulo, uhi = wilson(u, n)
        rows.append({"controller": ctrl, "samples": n, "passed": x, "pass_rate": x / n if n else math.nan,
                     "ci_low": lo, "ci_high": hi, "failed_to_fly": int((g["status"] == "failed").sum()),
                     "undetermined": u, "undetermined_rate": u / n if n else math.nan,
                     "undetermined_ci_low": ulo, "undetermined_ci_high": uhi})
    return pd.DataFrame(rows)


def pass_table(df: pd.DataFrame) -> list[str]:
    """The pass rates as text lines (what ``harness campaign`` prints)."""
    if df.empty:
        return ["no results"]
    lines = [f"{'controller':<24} {'pass rate':>9}  95% CI           passed/samples  undetermined (95% CI)"]
    for r in pass_rates(df).itertuples():
        lines.append(f"{r.controller:<24} {r.pass_rate:>9.3f}  [{r.ci_low:.3f}, {r.ci_high:.3f}]   "
                     f"{f'{r.passed}/{r.samples}':<14}  {r.undetermined} ({r.undetermined_rate:.3f} "
                     f"[{r.undetermined_ci_low:.3f}, {r.undetermined_ci_high:.3f}])")
    return lines


def metric_columns(df: pd.DataFrame) -> list[str]:
    """The cost and ``metrics.*`` columns of a results table (a metric the table also holds as a cost column,
    ``metrics.jperf``, once)."""
    costs = [c for c in ("jperf", "j_normalised") if c in df]
    return costs + sorted(c for c in df if c.startswith("metrics.") and c.removeprefix("metrics.") not in costs)


def _metric_flown(df: pd.DataFrame) -> pd.Series:
    """Per row, whether the run was flown (it has a metric): a sample whose trim failed has none."""
    cols = [c for c in df if c.startswith("metrics.")]
    if not cols:
        return df["status"] != "failed"
    return df[cols].apply(pd.to_numeric, errors="coerce").notna().any(axis=1)


def margins(df: pd.DataFrame) -> pd.DataFrame:
    """Per row of a results table, the run's ``margin`` and the ``criterion`` that sets it: what
    :func:`harness.falsify.objective.robustness` gives the run alone (its smallest normalised criterion margin;
    :data:`~harness.falsify.objective.PENALTY` for a run that did not end ok, or a failed criterion without a
    margin; :data:`~harness.falsify.objective.UNMEASURED` with nothing to score), NaN for a run never flown.
    The same rules over whole columns (tests/test_report_readability.py holds the two to agree): per row in
    Python a million-run campaign took minutes."""
    n = len(df)
    names = [c[len("criteria."):-len(".passed")] for c in df.columns
             if c.startswith("criteria.") and c.endswith(".passed")]
    # column 0 the status, then each criterion in the table's order: a score (inf: not scored) and whether it is
    # a stated value rather than a measured margin (it wins a tie, as in robustness)
    score = np.full((n, len(names) + 1), np.inf)
    stated = np.zeros((n, len(names) + 1), bool)
    bad_status = (df["status"] != "ok").to_numpy(bool)
    score[bad_status, 0], stated[:, 0] = PENALTY, True
    for j, name in enumerate(names, 1):
        p = df[f"criteria.{name}.passed"].astype("boolean")
        judged, ok = p.notna().to_numpy(bool), p.fillna(False).to_numpy(bool)
        col = f"criteria.{name}.margin_nd"
        m = pd.to_numeric(df[col], errors="coerce").to_numpy(float) if col in df else np.full(n, np.nan)
        fin = np.isfinite(m)
        score[judged & fin, j] = m[judged & fin]
        discrete = judged & ~ok & ~fin
        score[discrete, j], stated[discrete, j] = PENALTY, True
    low = score.min(axis=1)
    at = score == low[:, None]
    pick = np.where((at & stated).any(axis=1), np.argmax(at & stated, axis=1), np.argmax(at, axis=1))
    labels = np.array(["status", *names], dtype=object)
    scored = np.isfinite(low)
    margin = np.where(scored, low, UNMEASURED)
    crit = np.where(scored, labels[pick], "")
    flown = _metric_flown(df).to_numpy(bool)
    margin[~flown], crit[~flown] = np.nan, ""
    return pd.DataFrame({"margin": margin, "criterion": crit}, index=df.index)


def _bins(x: pd.Series) -> np.ndarray:
    """Bin labels of a parameter: its quintiles, or its values when it takes six or fewer (a grid, a choice)."""
    if _numeric(x) and x.nunique() > 6:
        return pd.qcut(x.to_numpy(float), 5, labels=False, duplicates="drop").astype(float)
    codes = pd.Series(x.astype(str)).astype("category").cat.codes.to_numpy(float)
    return codes


def influence(x: pd.Series, margin: np.ndarray) -> float:
    """How much of the ordering of ``margin`` the parameter ``x`` explains: eta^2 of the margin's ranks between
    the parameter's bins (:func:`_bins`), 0 (none) to 1 (the parameter alone orders the margin); NaN with fewer
    than 4 runs. Ranks, so that one diverged run does not outweigh the rest; bins, so that an effect at both
    ends (a step of either sign) counts, which a rank correlation would miss."""
    from scipy.stats import rankdata

    m = np.asarray(margin, dtype=float)
    ok = ~np.isnan(m) & x.notna().to_numpy()
    if ok.sum() < 4:
        return math.nan
    r = rankdata(m[ok])
    b = _bins(x[ok])
    total = float(((r - r.mean()) ** 2).sum())
    if total == 0:
        return 0.0
    between = sum(float((b == k).sum()) * (float(r[b == k].mean()) - float(r.mean())) ** 2 for k in np.unique(b))
    return between / total


def _spec_kind(c, path: str) -> str:
    d = getattr(getattr(c, "spec", None), "dispersions", {}).get(path)
    return getattr(d, "kind", "grid") if d is not None else "grid"


def _influence_table(c, df: pd.DataFrame, m: pd.DataFrame, paths: list[str]) -> pd.DataFrame:
    """eta^2 (:func:`influence`) of each parameter per controller, and the largest; rows by that, largest first.
    A ``follow`` or ``constant`` dispersion is not ranked (it repeats another parameter, or never moves)."""
    ctrls = list(dict.fromkeys(df["controller"]))
    rows = []
    for p in paths:
        if _spec_kind(c, p) in ("follow", "constant") or df[p].nunique() < 2:
            continue
        per = {ctrl: influence(df.loc[g.index, p], m.loc[g.index, "margin"].to_numpy())
               for ctrl, g in df.groupby("controller", sort=False)}
        vals = [v for v in per.values() if math.isfinite(v)]
        rows.append({"path": p, **{ctrl: per.get(ctrl, math.nan) for ctrl in ctrls},
                     "largest": max(vals) if vals else math.nan})
    t = pd.DataFrame(rows, columns=["path", *ctrls, "largest"])
    return t.sort_values("largest", ascending=False, kind="stable", na_position="last").reset_index(drop=True)


def _sampled(df: pd.DataFrame) -> pd.DataFrame:
    """At most :data:`MAP_ROWS` runs per controller (a fixed random subset)."""
    parts = [g if len(g) <= MAP_ROWS else g.sample(MAP_ROWS, random_state=0)
             for _, g in df.groupby("controller", sort=False)]
    return pd.concat(parts).sort_index() if parts else df


def worst(df: pd.DataFrame, n: int = 10, m: pd.DataFrame | None = None) -> dict[str, pd.DataFrame]:
    """Per controller the ``n`` worst samples: failing, then undetermined, then passing; within each, failed to
    fly first, then by margin (:func:`margins`, smallest first), then Jperf (highest first). Each row gains
    ``failing`` (the criteria it fails), ``margin`` and ``margin_criterion`` (``m``: :func:`margins` of ``df``,
    computed when None)."""
    bad = ~passed(df)
    m = margins(df) if m is None else m
    key = df.assign(_fail=bad.astype(int) + (bad & ~undetermined(df)).astype(int),
                    _flew=df["status"] != "failed", _m=m["margin"].fillna(-np.inf), _j=df["jperf"].fillna(np.inf),
                    failing=failing(df), margin=m["margin"], margin_criterion=m["criterion"])
    out = {}
    for ctrl, g in key.groupby("controller", sort=False):
        g = g.sort_values(["_fail", "_flew", "_m", "_j"], ascending=[False, True, True, False], kind="stable")
        out[ctrl] = g.head(n).drop(columns=["_fail", "_flew", "_m", "_j"])
    return out


def refly_command(source: str, k: int, plant: str) -> str:
    """The shell command that exports sample ``k`` and flies it alone."""
    return (f"harness campaign {source} --sample {k} --export sample_{k}.yaml && "
            f"harness run sample_{k}.yaml --plant {plant}")


def _numeric(s: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s)


def _positions(col: pd.Series) -> tuple[np.ndarray, list[str] | None]:
    """A parameter's values as x positions, and the category names of a non-numeric one (else None)."""
    if _numeric(col):
        return col.to_numpy(float), None
    cats = list(dict.fromkeys(col.astype(str)))
    return col.astype(str).map({c: j for j, c in enumerate(cats)}).to_numpy(float), cats


def _figures(df: pd.DataFrame, c, ranked: pd.DataFrame, m: pd.DataFrame) -> dict[str, bytes]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.ticker import FuncFormatter

    figs: dict[str, bytes] = {}
    base = getattr(c, "base", None)
    ctrls = list(dict.fromkeys(df["controller"]))
    colour = {ctrl: f"C{i % 10}" for i, ctrl in enumerate(ctrls)}
    ok = passed(df).to_numpy(bool)
    und = undetermined(df).to_numpy(bool)

    def save(name: str, fig) -> None:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)  # fixed margins (grid): one draw, no tight-layout passes
        plt.close(fig)
        figs[name] = buf.getvalue()

    def grid(nrow: int, ncol: int, w: float, h: float, *, left=0.75, right=0.2, top=0.35, bottom=0.75,
             hgap=0.95, wgap=0.65):
        """``nrow`` x ``ncol`` panels of w x h inches with margins and gaps in inches (room for the
        titles, the rotated controller names and the labels), so no layout pass measures the text."""
        W = left + right + ncol * w + (ncol - 1) * wgap
        H = top + bottom + nrow * h + (nrow - 1) * hgap
        fig, axes = plt.subplots(nrow, ncol, figsize=(W, H), squeeze=False)
        fig.subplots_adjust(left=left / W, right=1 - right / W, top=1 - top / H, bottom=bottom / H,
                            wspace=wgap / w, hspace=hgap / h)
        return fig, axes

    rates = pass_rates(df)
    fig, axes = grid(1, 1, max(3.0, 1.0 * len(ctrls)), 2.2, left=0.9, bottom=1.0)
    ax = axes[0, 0]
    x = np.arange(len(rates))
    ax.bar(x, rates["pass_rate"], color=[colour[ctrl] for ctrl in rates["controller"]])
    below = (rates["pass_rate"] - rates["ci_low"]).clip(lower=0)  # round-off at 0% and 100%
    above = (rates["ci_high"] - rates["pass_rate"]).clip(lower=0)
    ax.errorbar(x, rates["pass_rate"], yerr=[below, above], fmt="none", ecolor="k", capsize=4)
    if rates["undetermined"].any():  # stacked above the passes: not passes, not failures either
        ax.bar(x, rates["undetermined_rate"], bottom=rates["pass_rate"], color="#ffb300", alpha=0.5, hatch="//",
               label="undetermined")
        ax.legend(fontsize=7, loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False)
    ax.set_xticks(x, rates["controller"], rotation=20, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("pass rate [-]\n(95% Wilson CI)")
    save("pass_rate", fig)

    sub = _sampled(df)
    sm = m.loc[sub.index, "margin"].to_numpy(float)
    pos = df.index.get_indexer(sub.index)
    sok, sund = ok[pos], und[pos]
    sfail = ~sok & ~sund
    # red below 0 (deeper red: further beyond the limit, to 3 limits), blue above; yellow near 0 stays visible
    norm = TwoSlopeNorm(vmin=MARGIN_LOW, vcenter=0.0, vmax=MARGIN_HIGH)
    top = list(ranked["path"][:2])
    shapes = (("o", sok, 18, "passes"), ("s", sund, 22, "undetermined"), ("X", sfail, 40, "fails"))

    def margin_axis(ax, values: np.ndarray) -> None:
        """A margin axis with its 0 drawn: linear while every margin is within 2 limits of 0, else linear
        within one limit and logarithmic beyond (a diverged run 30 limits out would flatten the rest)."""
        ax.axhline(0, color="k", lw=0.6)
        fin = values[np.isfinite(values)]
        if len(fin) and np.abs(fin).max() > 2.0:
            ax.set_yscale("symlog", linthresh=1.0)
            ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))

    if top:
        ncol = min(3, len(ctrls))
        nrow = math.ceil(len(ctrls) / ncol)
        fig, axes = grid(nrow, ncol, 3.6, 3.0, left=0.95, right=1.3, top=0.5, bottom=0.95, hgap=1.15, wgap=0.9)
        xcol, cats_x = _positions(sub[top[0]])
        if len(top) > 1:
            ycol, cats_y = _positions(sub[top[1]])
        else:
            ycol, cats_y = sm, None
        rng = np.random.default_rng(0)  # spread the points of a category sideways, else they stack on one spot
        jx = xcol + (rng.uniform(-0.25, 0.25, len(xcol)) if cats_x else 0.0)
        jy = ycol + (rng.uniform(-0.25, 0.25, len(ycol)) if cats_y else 0.0)
        sc = None
        for k, ctrl in enumerate(ctrls):
            ax = axes.ravel()[k]
            sel = (sub["controller"] == ctrl).to_numpy()
            for marker, which, size, _ in shapes:
                w = sel & which & np.isfinite(sm)
                sc = ax.scatter(jx[w], jy[w], c=np.clip(sm[w], MARGIN_LOW, MARGIN_HIGH), cmap="RdYlBu", norm=norm,
                                s=size, marker=marker, edgecolors="0.15", linewidths=0.5)
            gone = sel & np.isnan(sm)
            ax.scatter(jx[gone], jy[gone], marker="+", s=30, color="0.5")
            n_bad = int((sel & ~sok).sum())
            ax.set_title(f"{ctrl}: {n_bad} of {int(sel.sum())} not passing", fontsize=9)
            ax.set_xlabel(_axis_label(base, top[0], 38), fontsize=8)
            if len(top) > 1:
                ax.set_ylabel(_axis_label(base, top[1], 34), fontsize=8)
            else:
                ax.set_ylabel("margin [-]", fontsize=8)
                margin_axis(ax, sm)
            if cats_x:
                ax.set_xticks(range(len(cats_x)), cats_x)
            if cats_y:  # upright names would run into the axis label
                ax.set_yticks(range(len(cats_y)), cats_y, rotation=90, va="center")
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        for ax in axes.ravel()[len(ctrls):]:
            ax.set_visible(False)
        if sc is not None:
            cb = fig.colorbar(sc, ax=list(axes.ravel()[:len(ctrls)]), fraction=0.04, pad=0.03)
            cb.set_label(f"margin: smallest criterion margin / limit [-]\n(< 0 fails; scale ends at {MARGIN_LOW:g} "
                         f"and {MARGIN_HIGH:g})", fontsize=7.5)
            cb.ax.tick_params(labelsize=7)
        handles = [plt.Line2D([], [], ls="", marker=mk, mfc="white", mec="0.15", label=lab) for mk, _, _, lab in shapes]
        handles.append(plt.Line2D([], [], ls="", marker="+", color="0.5", label="never flown"))
        fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=7.5, frameon=False)
        save("failure_map", fig)

    params = list(ranked["path"])
    if params:
        ncol = min(3, len(params))
        nrow = math.ceil(len(params) / ncol)
        fig, axes = grid(nrow, ncol, 3.4, 2.3, left=0.8, top=0.75, bottom=0.8, hgap=1.05, wgap=0.75)
        for k, p in enumerate(params):
            ax = axes.ravel()[k]
            xs, cats = _positions(sub[p])
            for ctrl in ctrls:
                sel = (sub["controller"] == ctrl).to_numpy()
                for marker, which, size, _ in shapes:
                    w = sel & which
                    ax.scatter(xs[w], sm[w], s=0.6 * size, marker=marker, color=colour[ctrl], alpha=0.75, lw=0,
                               label=ctrl if marker == "o" else None)
            margin_axis(ax, sm)
            ax.set_xlabel(_axis_label(base, p, 40), fontsize=8)
            ax.set_ylabel("margin [-]", fontsize=8)
            ax.set_title(f"\u03b7\u00b2 = {ranked.loc[k, 'largest']:.2f}", fontsize=8)
            if cats:
                ax.set_xticks(range(len(cats)), cats)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        for ax in axes.ravel()[len(params):]:
            ax.set_visible(False)
        handles = [plt.Line2D([], [], ls="", marker="o", color=colour[ctrl], label=ctrl) for ctrl in ctrls]
        handles += [plt.Line2D([], [], ls="", marker=mk, mfc="white", mec="0.3", label=lab) for mk, _, _, lab in shapes]
        fig.legend(handles=handles, loc="upper center", ncol=len(handles), fontsize=7, frameon=False)
        save("parameters", fig)
    return figs


def criteria_columns(df: pd.DataFrame) -> list[str]:
    """The ``criteria.NAME.passed`` columns of a results table, sorted."""
    return sorted(c for c in df if c.startswith("criteria.") and c.endswith(".passed"))


def failing(df: pd.DataFrame) -> pd.Series:
    """Per row, the criteria it fails, comma-separated."""
    out = pd.Series([""] * len(df), index=df.index, dtype=object)
    for col in criteria_columns(df):
        name = col.removeprefix("criteria.").removesuffix(".passed")
        bad = df[col].astype("boolean").eq(False).fillna(False).to_numpy(bool)
        out[bad] = [f"{o}, {name}" if o else name for o in out[bad]]
    return out


def metric_groups(df: pd.DataFrame) -> list[tuple[str, list[str]]]:
    """The metric columns of a results table in :data:`METRIC_GROUPS` (non-empty groups, in that order;
    "other" last)."""
    groups: dict[str, list[str]] = {title: [] for title, _ in METRIC_GROUPS}
    groups["other"] = []
    for col in metric_columns(df):
        name = col.removeprefix("metrics.")
        title = next((t for t, prefixes in METRIC_GROUPS if name.startswith(prefixes)), "other")
        groups[title].append(col)
    return [(t, cols) for t, cols in groups.items() if cols]


def metric_summary(df: pd.DataFrame, columns: list[str] | None = None) -> tuple[list[str], list[list[str]]]:
    """Rows: each metric (``columns``, default all), its unit; columns: median [5%, 95%] per controller."""
    ctrls = list(dict.fromkeys(df["controller"]))
    rows = []
    for m in metric_columns(df) if columns is None else columns:
        name = m.removeprefix("metrics.")
        cells = [name, metric_unit(name) or "-"]
        for ctrl in ctrls:
            v = pd.to_numeric(df.loc[df["controller"] == ctrl, m], errors="coerce").to_numpy(float)
            v = v[np.isfinite(v)]
            cells.append(f"{_fmt(np.median(v))} [{_fmt(np.quantile(v, .05))}, {_fmt(np.quantile(v, .95))}]"
                         if len(v) else "-")
        rows.append(cells)
    return ["metric", "unit", *ctrls], rows


def _count(failed: int, n: int) -> str:
    """"62 of 200 (31%)": a count of runs and its share."""
    return f"{failed} of {n} ({100 * failed / n:.0f}%)" if n else "-"


def criteria_summary(df: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Rows: each criterion, those failed most first; columns: per controller, the runs failing it of the runs
    it judged, "62 of 200 (31%)" (a run where it was not judged, waived or undetermined, is not counted)."""
    ctrls = list(dict.fromkeys(df["controller"]))
    rows = []
    for col in criteria_columns(df):
        cells, total = [col.removeprefix("criteria.").removesuffix(".passed")], 0
        for ctrl in ctrls:
            v = df.loc[df["controller"] == ctrl, col].dropna()
            bad = int((~v.astype(bool)).sum())
            total += bad
            cells.append(_count(bad, len(v)))
        rows.append((total, cells))
    rows.sort(key=lambda r: -r[0])
    return ["criterion: runs failing it, of the runs it judged", *ctrls], [r for _, r in rows]


def _rate(r) -> str:
    """The undetermined rate of a :func:`pass_rates` row with its Wilson interval."""
    return f"{r.undetermined_rate:.3f} [{r.undetermined_ci_low:.3f}, {r.undetermined_ci_high:.3f}]"


def _cell(v) -> str:
    if v is None:  # a verdict_reason missing from rows flown before it existed
        return ""
    if isinstance(v, float):
        return _fmt(v)
    return str(v)


# -- the report's content, shared by the Markdown and the HTML page --------------------------------------
_PASS_NOTE = "An undetermined run (no criterion failed, one could not be judged) is not a pass."
_PASS_HEAD = ["controller", "passed", "samples", "pass rate", "95% CI (Wilson)", "undetermined",
              "undetermined rate (95% CI)", "failed to fly"]
_MARGIN_NOTE = ("The margin of a run is its smallest criterion margin divided by the size of the limit (0.3: 30% "
                "of the limit left; below 0 the criterion fails), -1 for a run that did not end ok or failed a "
                "criterion that has no continuous margin (harness/falsify/objective.py).")
_REFLY_NOTE = ("Each command exports the sample as a scenario file (<code>harness campaign FILE --sample K "
               "--export PATH</code>) and flies it alone (<code>harness run PATH</code>), with plots.")


def _pass_rows(df: pd.DataFrame) -> tuple[list[list[str]], list[list[str]]]:
    rows, cells = [], []
    for r in pass_rates(df).itertuples():
        rows.append([str(r.controller), str(r.passed), str(r.samples), f"{r.pass_rate:.3f}",
                     f"[{r.ci_low:.3f}, {r.ci_high:.3f}]", str(r.undetermined), _rate(r), str(r.failed_to_fly)])
        u = "undetermined" if r.undetermined else ""
        cells.append(["", "", "", "", "", u, u])
    return rows, cells


def _map_text(c, df: pd.DataFrame, ranked: pd.DataFrame) -> tuple[str, str]:
    """The paragraphs above the failure map: which parameters it shows, and by what measure ("" without a map)."""
    base = getattr(c, "base", None)
    if ranked.empty:
        return ("No criteria recorded: there is no margin to map." if not criteria_columns(df) else
                "No dispersed parameter varies: there is no map."), ""
    top = list(ranked["path"][:2])
    names = " and ".join(f"{field_label(base, p)[0]} (\u03b7\u00b2 {ranked.loc[i, 'largest']:.2f})"
                         for i, p in enumerate(top))
    n = int(df.groupby("controller").size().min())
    chance = 4 / max(n - 1, 1)
    sampled = (f" The map and the measure read a random {MAP_ROWS} runs of each controller."
               if len(df) > MAP_ROWS * df["controller"].nunique() else "")
    weak = [field_label(base, p)[0] for i, p in enumerate(top) if not ranked.loc[i, "largest"] > chance]
    caveat = (f" {' and '.join(weak)} explain{'s' if len(weak) == 1 else ''} no more than chance would: the margin "
              "does not depend on it here." if weak else "")
    return (f"The parameters that matter most are {names}.{caveat}",
            "Measure: \u03b7\u00b2 of the margin's ranks between the parameter's quintiles (or its values, when it "
            "takes six or fewer): the share of the ordering of the margin the parameter alone explains, 0 none, 1 "
            f"all; the largest over the controllers (by chance alone about {chance:.2f} with {n} runs a "
            f"controller). {_MARGIN_NOTE}{sampled}")


def _influence_rows(c, ranked: pd.DataFrame, ctrls: list[str]) -> tuple[list[str], list[list[str]]]:
    base = getattr(c, "base", None)
    head = ["parameter", "unit", "path", *[f"\u03b7\u00b2 {ctrl}" for ctrl in ctrls]]
    rows = []
    for _, r in ranked.iterrows():
        label, unit, _ = field_label(base, r["path"])
        rows.append([label, unit or "-", r["path"], *[_fmt(r[ctrl], ".2f") for ctrl in ctrls]])
    return head, rows


def _why(r) -> str:
    """Why a run is not a pass: its verdict reason (the first criterion it fails, with value and limit; why it is
    undetermined), the other criteria it fails, else the flight's reason."""
    reason = str(r.get("verdict_reason") or "")
    fails = [f for f in str(r.get("failing") or "").split(", ") if f and not reason.startswith(f + " ")]
    if reason and fails:  # the rest by count: the criteria table above says which fail most
        return f"{reason}; +{len(fails)} more"
    return reason or ", ".join(fails) or str(r.get("reason") or "")


def _worst_rows(c, df: pd.DataFrame, g: pd.DataFrame, plant: str) -> tuple[list[str], list[list[str]]]:
    base = getattr(c, "base", None)
    paths = list(c.paths)
    labels = []
    for p in paths:
        label, unit, _ = field_label(base, p)
        labels.append(f"{label} [{unit}]" if unit else label)
    head = ["sample", *labels, "verdict", "why", "margin (criterion)", "Jperf", "re-fly"]
    rows = []
    for _, r in g.iterrows():
        margin = f"{_fmt(r['margin'], '.3g')} ({r['margin_criterion']})" if r["margin_criterion"] else \
            _fmt(r["margin"], ".3g")
        rows.append([str(int(r["sample"])), *[_cell(r[p]) for p in paths], _cell(r["verdict"]), _why(r), margin,
                     _cell(r["jperf"]), refly_command(c.source, int(r["sample"]), plant)])
    return head, rows


def _dispersion_rows(c, df: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    base = getattr(c, "base", None)
    spec = getattr(c, "spec", None)
    dists = getattr(spec, "dispersions", {}) or {}
    grid_ = getattr(spec, "grid", {}) or {}
    rows = []
    for p in c.paths:
        label, unit, desc = field_label(base, p)
        d = dists.get(p)
        value = getattr(d, d.kind, None) if d is not None and hasattr(d, "kind") else None
        if hasattr(value, "model_dump"):
            value = ", ".join(f"{k} {v}" for k, v in value.model_dump(exclude_none=True).items())
        how = (f"{d.kind}: {value}" if d is not None and hasattr(d, "kind") else
               f"grid: {grid_[p]}" if p in grid_ else "-")
        col = df[p]
        seen = (f"{_fmt(col.min(), '.4g')} to {_fmt(col.max(), '.4g')}" if _numeric(col) and len(col)
                else ", ".join(sorted(map(str, col.unique()))[:6]))
        rows.append([label, unit or "-", p, how, seen, desc])
    return ["parameter", "unit", "path", "dispersion", "values flown", "meaning (scenario schema)"], rows


@dataclass
class _Analysis:
    """What both renderers and the figures read, computed once: the controllers, each run's margin
    (:func:`margins`), the parameters ranked by :func:`influence` (:func:`_influence_table`), and each
    section's table (head and rows), which the renderers only format."""

    ctrls: list[str]
    m: pd.DataFrame
    ranked: pd.DataFrame
    pass_rows: list
    pass_cells: list
    map_text: tuple[str, str]
    influence: tuple | None  # head, rows
    criteria: tuple | None  # head, the rows of criteria that failed, the names of those that never did
    worst: dict[str, tuple]  # per controller: head, rows
    dispersions: tuple | None  # head, rows
    metrics: list[tuple[str, int, tuple]]  # per group: title, number of metrics, (head, rows)


def _analysis(c, df: pd.DataFrame, plant: str) -> _Analysis:
    """The :class:`_Analysis` of campaign ``c``'s table ``df`` on ``plant``."""
    ctrls = list(dict.fromkeys(df["controller"]))
    m = margins(df)
    sub = _sampled(df)
    # without criteria every run scores the same: there is nothing to map
    paths = list(c.paths) if criteria_columns(df) else []
    ranked = _influence_table(c, sub, m.loc[sub.index], paths)
    crit = None
    if criteria_columns(df):
        head, rows = criteria_summary(df)
        failed = [r for r in rows if any(not x.startswith("0 of") and x != "-" for x in r[1:])]
        crit = (head, failed, [r[0] for r in rows if r not in failed])
    pass_rows, pass_cells = _pass_rows(df)
    return _Analysis(ctrls, m, ranked, pass_rows, pass_cells, _map_text(c, df, ranked),
                     None if ranked.empty else _influence_rows(c, ranked, ctrls), crit,
                     {ctrl: _worst_rows(c, df, g, plant) for ctrl, g in worst(df, m=m).items()},
                     _dispersion_rows(c, df) if c.paths else None,
                     [(title, len(cols), metric_summary(df, cols)) for title, cols in metric_groups(df)])


def _details_html(summary: str, inner: str) -> str:
    return f"<details><summary>{html.escape(summary)}</summary>{inner}</details>"


def markdown(c, df: pd.DataFrame, plant: str, figures: dict[str, bytes], analysis: _Analysis | None = None) -> str:
    """The campaign report in Markdown (figures in ``figures/``); ``analysis`` what :func:`_analysis` gives
    (computed when None)."""
    from harness.report.htmlpage import md_table

    a = analysis or _analysis(c, df, plant)
    lines = [f"# Campaign {c.spec.name}", "", *([c.spec.description, ""] if c.spec.description else []),
             (f"{c.n_samples} samples of `{c.scenario_path}` on the **{plant}** plant ({c.spec.sampling} sampling, "
              f"seed {c.spec.seed}), {len(df)} runs."), ""]
    if not judged(df):
        lines += ["No verdicts recorded: a run counts as passing when its status is `ok`.", ""]
    lines += ["## Pass rate", "", _PASS_NOTE, "", *md_table(_PASS_HEAD, a.pass_rows), ""]
    if "pass_rate" in figures:
        lines += ["![pass rate](figures/pass_rate.png)", ""]
    what, how = a.map_text
    lines += ["## Where it fails", "", what, "", *([how, ""] if how else [])]
    if "failure_map" in figures:
        lines += ["![failure map](figures/failure_map.png)", ""]
    if a.influence is not None:
        lines += [*md_table(*a.influence), ""]
    if a.criteria is not None:
        head, failed, never = a.criteria
        lines += ["### Criteria", ""]
        lines += [*md_table(head, failed), ""] if failed else ["No criterion failed.", ""]
        if never:
            lines += [f"Never failed: {', '.join(never)}.", ""]
    lines += ["## Worst samples", "", _REFLY_NOTE.replace("<code>", "`").replace("</code>", "`"), ""]
    for ctrl, (head, rows) in a.worst.items():
        rows = [[*r[:-1], f"`{r[-1]}`"] for r in rows]
        lines += [f"### {ctrl}", "", *md_table(head, rows), ""]
    if "parameters" in figures:
        lines += ["## Every dispersed parameter", "", "The margin of every run against each parameter, "
                  "the parameters by \u03b7\u00b2.", "", "![parameters](figures/parameters.png)", ""]
    if a.dispersions is not None:
        lines += ["<details><summary>The dispersions</summary>", "", *md_table(*a.dispersions), "", "</details>",
                  ""]
    if a.metrics:
        lines += ["## Metrics (median [5%, 95%])", ""]
        for title, n, summary in a.metrics:
            lines += [f"<details><summary>{title} ({n})</summary>", "", *md_table(*summary), "", "</details>", ""]
    return "\n".join(lines)


def html_page(c, df: pd.DataFrame, plant: str, figures: dict[str, bytes], analysis: _Analysis | None = None) -> str:
    """The campaign report as one self-contained HTML page (figures embedded); ``analysis`` as in
    :func:`markdown`."""
    from harness.report.htmlpage import esc, img, page, table

    def fig(name: str, alt: str) -> str:
        return img(figures[name], alt) if name in figures else ""

    a = analysis or _analysis(c, df, plant)
    body = [f"<h1>Campaign {esc(c.spec.name)}</h1>", f"<p>{esc(c.spec.description)}</p>" if c.spec.description
            else "", (f"<p>{c.n_samples} samples of <code>{esc(c.scenario_path)}</code> on the <b>{esc(plant)}</b> "
                      f"plant ({esc(c.spec.sampling)} sampling, seed {c.spec.seed}), {len(df)} runs.</p>")]
    if not judged(df):
        body.append("<p>No verdicts recorded: a run counts as passing when its status is <code>ok</code>.</p>")
    body += ["<h2>Pass rate</h2>", f"<p>{esc(_PASS_NOTE)}</p>",
             "<div class='side'>" + table(_PASS_HEAD, a.pass_rows, cell_classes=a.pass_cells)
             + fig("pass_rate", "pass rate") + "</div>"]
    what, how = a.map_text
    body += ["<h2>Where it fails</h2>", f"<p>{esc(what)}</p>", f"<p class='how'>{esc(how)}</p>" if how else "",
             fig("failure_map", "failure map")]
    if a.influence is not None:
        body.append(table(*a.influence))
    if a.criteria is not None:
        head, failed, never = a.criteria
        body.append("<h3>Criteria</h3>" + (table(head, failed) if failed else "<p>No criterion failed.</p>"))
        if never:
            body.append(f"<p>Never failed: {esc(', '.join(never))}.</p>")
    body += ["<h2>Worst samples</h2>", f"<p>{_REFLY_NOTE}</p>"]
    for ctrl, (head, rows) in a.worst.items():
        classes = [str(r[len(head) - 5]) if str(r[len(head) - 5]) in ("pass", "fail", "undetermined") else ""
                   for r in rows]
        cells = [[""] * (len(head) - 1) + ["refly"] for _ in rows]
        body += [f"<h3>{esc(ctrl)}</h3>", table(head, rows, classes, cells)]
    if "parameters" in figures:
        body += ["<h2>Every dispersed parameter</h2>",
                 "<p>The margin of every run against each parameter, the parameters by \u03b7\u00b2.</p>",
                 fig("parameters", "margin against each parameter")]
    if a.dispersions is not None:
        body.append(_details_html("The dispersions", table(*a.dispersions)))
    if a.metrics:
        body.append("<h2>Metrics (median [5%, 95%])</h2>")
        body += [_details_html(f"{title} ({n})", table(*summary)) for title, n, summary in a.metrics]
    # side by side: the pass-rate table and its bar chart; the re-fly commands in code type
    style = ("<style>.side{display:grid;grid-template-columns:max-content 24em;gap:2em;align-items:start}"
             ".side img{width:24em}p.how{font-size:85%;color:#444}td.refly{font-family:monospace;font-size:80%}"
             "summary{cursor:pointer;margin:0.3em 0}</style>")
    return page(f"Campaign {c.spec.name}", [style, *body])


def write_report(out: Path, c, df: pd.DataFrame, plant: str) -> None:
    """Write ``report.md``, ``report.html`` and the figures into the campaign directory ``out`` (nothing for
    an empty table).
    """
    from harness.report.output import write_atomic

    if df.empty:
        return
    analysis = _analysis(c, df, plant)
    figures = _figures(df, c, analysis.ranked, analysis.m)
    for name, data in figures.items():
        write_atomic(out / "figures" / f"{name}.png", data)
    write_atomic(out / "report.md", markdown(c, df, plant, figures, analysis).encode())
    write_atomic(out / "report.html", html_page(c, df, plant, figures, analysis).encode())
