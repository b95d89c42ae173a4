"""A campaign's report: ``report.html`` (one file, figures embedded) and ``report.md`` (figures beside it,
in ``figures/``), both read from the results table only.

A run passes when its verdict is ``pass``; on a branch without verdicts (an empty ``verdict``) a run
counts as passing when its status is ``ok``, and the report says so. A run whose verdict is
``undetermined`` (no criterion failed, but one could not be judged: no final window, a step watched
too briefly) is not a pass: its count and rate, with their Wilson interval, stand in a column of their
own beside the pass rate, and its ``verdict_reason`` is shown among the worst samples. A results table
written before ``verdict_reason`` existed (no such column) still reads.
"""
from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import numpy as np
import pandas as pd

from harness.report.results import fmt as _fmt

__all__ = ["Z95", "criteria_columns", "criteria_summary", "failing", "html_page", "judged", "markdown",
           "metric_columns", "metric_summary", "pass_rates", "pass_table", "passed", "refly_command", "undetermined",
           "wilson", "worst", "write_report"]

Z95 = 1.959963984540054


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
    """The cost and ``metrics.*`` columns of a results table."""
    return [c for c in ("jperf", "j_normalised") if c in df] + sorted(c for c in df if c.startswith("metrics."))


def worst(df: pd.DataFrame, n: int = 10) -> dict[str, pd.DataFrame]:
    """Per controller the ``n`` worst samples: failing, then undetermined, then passing; within each, failed to
    fly first, then by Jperf (highest first)."""
    # failing before undetermined before passing
    bad = ~passed(df)
    key = df.assign(_fail=bad.astype(int) + (bad & ~undetermined(df)).astype(int),
                    _flew=df["status"] != "failed", _j=df["jperf"].fillna(np.inf), failing=failing(df))
    out = {}
    for ctrl, g in key.groupby("controller", sort=False):
        g = g.sort_values(["_fail", "_flew", "_j"], ascending=[False, True, False], kind="stable")
        out[ctrl] = g.head(n).drop(columns=["_fail", "_flew", "_j"])
    return out


def refly_command(source: str, k: int, plant: str) -> str:
    """The shell command that exports sample ``k`` and flies it alone."""
    return (f"harness campaign {source} --sample {k} --export sample_{k}.yaml && "
            f"harness run sample_{k}.yaml --plant {plant}")


def _numeric(s: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s)


def _figures(df: pd.DataFrame, paths: list[str]) -> dict[str, bytes]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: dict[str, bytes] = {}
    ctrls = list(dict.fromkeys(df["controller"]))
    colour = {c: f"C{i % 10}" for i, c in enumerate(ctrls)}
    ok = passed(df)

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
    ax.bar(x, rates["pass_rate"], color=[colour[c] for c in rates["controller"]])
    below = (rates["pass_rate"] - rates["ci_low"]).clip(lower=0)  # round-off at 0% and 100%
    above = (rates["ci_high"] - rates["pass_rate"]).clip(lower=0)
    ax.errorbar(x, rates["pass_rate"], yerr=[below, above], fmt="none", ecolor="k", capsize=4)
    if rates["undetermined"].any():  # stacked above the passes: not passes, not failures either
        ax.bar(x, rates["undetermined_rate"], bottom=rates["pass_rate"], color="#ffb300", alpha=0.5, hatch="//",
               label="undetermined")
        ax.legend(fontsize=7, loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False)
    ax.set_xticks(x, rates["controller"], rotation=20, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("pass rate (95% Wilson CI)")
    save("pass_rate", fig)

    metrics = [m for m in metric_columns(df) if _numeric(df[m]) and np.isfinite(df[m].to_numpy(float)).any()]
    if metrics:
        # every metric's distribution in one panel (one row each, a box per controller), each scaled to
        # its range over the campaign, printed beside it: one axes instead of one per metric, which
        # cost seconds a report (matplotlib builds and draws every axes' ticks)
        fig, axes = grid(1, 1, 6.0, 0.32 * len(metrics) * max(1.0, 0.6 * len(ctrls)), left=2.3, right=1.6,
                         bottom=0.5, top=0.3)
        ax = axes[0, 0]
        nc = len(ctrls)
        width = 0.8 / nc
        ranges = []  # per metric: (log scale?, min, max) over the campaign
        for m in metrics:
            fin = df[m].to_numpy(float)
            fin = fin[np.isfinite(fin)]
            log = m in ("jperf", "j_normalised") and bool((fin > 0).all()) and fin.max() / fin.min() > 100
            ranges.append((log, fin.min(), fin.max()))
        for j, c in enumerate(ctrls):
            q = np.full((len(metrics), 5), np.nan)  # 5, 25, 50, 75, 95 % of each metric, scaled
            for i, (m, (log, lo, hi)) in enumerate(zip(metrics, ranges)):
                d = df.loc[df["controller"] == c, m].to_numpy(float)
                d = d[np.isfinite(d)]
                if log:
                    d, lo, hi = np.log10(d), math.log10(lo), math.log10(hi)
                if len(d):
                    q[i] = (np.percentile(d, (5, 25, 50, 75, 95)) - lo) / (hi - lo) if hi > lo else 0.5
            y = np.arange(len(metrics)) + (j - (nc - 1) / 2) * width
            # three collections a controller (a box plot draws seven artists a box: seconds per report)
            ax.hlines(y, q[:, 0], q[:, 4], color=colour[c], lw=0.8)
            ax.hlines(y, q[:, 1], q[:, 3], color=colour[c], lw=max(1.5, 40 * width / len(ctrls)), alpha=0.5,
                      label=c)
            ax.scatter(q[:, 2], y, marker="|", s=30, color="k", lw=1)
        ax.set_yticks(range(len(metrics)), [m.removeprefix("metrics.") for m in metrics], fontsize=7)
        for i, (log, lo, hi) in enumerate(ranges):
            ax.text(1.02, i, f"{lo:.3g} .. {hi:.3g}{' (log)' if log else ''}", fontsize=6, va="center",
                    transform=ax.get_yaxis_transform())
        ax.set_ylim(len(metrics) - 0.5, -0.5)
        ax.set_xlim(-0.05, 1.05)
        ax.set_xlabel("each metric scaled to its range over the campaign (printed right): 5-95% (line), "
                      "25-75% (bar), median (tick)",
                      fontsize=8)
        ax.legend(fontsize=7, loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=min(4, nc), frameon=False)
        save("metrics", fig)

    for i, p in enumerate(paths):
        fig, axes = grid(1, 2, 4.1, 2.3, left=0.9, wgap=0.9, bottom=0.6)
        a1, a2 = axes[0]
        col = df[p]
        numeric = _numeric(col)
        if numeric:
            xs = col.to_numpy(float)
        else:
            cats = list(dict.fromkeys(col.astype(str)))
            xs = col.astype(str).map({c: j for j, c in enumerate(cats)}).to_numpy(float)
        for c in ctrls:
            m = (df["controller"] == c).to_numpy()
            good, bad = m & ok.to_numpy(), m & ~ok.to_numpy()
            a1.scatter(xs[good], df["jperf"].to_numpy(float)[good], s=12, color=colour[c], marker="o", label=c)
            a1.scatter(xs[bad], df["jperf"].to_numpy(float)[bad], s=18, color=colour[c], marker="x")
            if numeric and len(np.unique(xs[m])) > 6:
                edges = np.unique(np.quantile(xs[m], np.linspace(0, 1, 7)))
                b = np.clip(np.digitize(xs[m], edges[1:-1]), 0, len(edges) - 2)
                centres = 0.5 * (edges[:-1] + edges[1:])
                rate = [ok.to_numpy()[m][b == j].mean() if (b == j).any() else np.nan for j in range(len(centres))]
                a2.plot(centres, rate, "o-", color=colour[c], label=c)
            else:
                vals = np.unique(xs[m])
                a2.plot(vals, [ok.to_numpy()[m][xs[m] == v].mean() for v in vals], "o-", color=colour[c], label=c)
        jp = df["jperf"].to_numpy(float)
        jp = jp[np.isfinite(jp)]
        if len(jp) and (jp > 0).all() and jp.max() / jp.min() > 100:
            a1.set_yscale("log")
        a1.set_xlabel(p)
        a1.set_ylabel("Jperf (x: fails)")
        a2.set_xlabel(p)
        a2.set_ylabel("pass rate")
        a2.set_ylim(-0.05, 1.05)
        if not numeric:
            for a in (a1, a2):
                a.set_xticks(range(len(cats)), cats)
        a2.legend(fontsize=7)
        save(f"param_{i}", fig)
    return figs


def _worst_columns(df: pd.DataFrame, paths: list[str]) -> list[str]:
    return ["sample", "seed", *paths, "status", "verdict", "failing", *(["verdict_reason"] if "verdict_reason" in df
                                                                       else []), "jperf", "reason"]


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


def metric_summary(df: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Rows: each metric; columns: median [5%, 95%] per controller."""
    ctrls = list(dict.fromkeys(df["controller"]))
    rows = []
    for m in metric_columns(df):
        cells = [m]
        for ctrl in ctrls:
            v = pd.to_numeric(df.loc[df["controller"] == ctrl, m], errors="coerce").to_numpy(float)
            v = v[np.isfinite(v)]
            cells.append(f"{_fmt(np.median(v))} [{_fmt(np.quantile(v, .05))}, {_fmt(np.quantile(v, .95))}]"
                         if len(v) else "-")
        rows.append(cells)
    return ["metric", *ctrls], rows


def criteria_summary(df: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Rows: each criterion; columns: the fraction of judged runs failing it, per controller."""
    ctrls = list(dict.fromkeys(df["controller"]))
    rows = []
    for col in criteria_columns(df):
        cells = [col.removeprefix("criteria.").removesuffix(".passed")]
        for ctrl in ctrls:
            v = df.loc[df["controller"] == ctrl, col].dropna()
            cells.append(f"{(~v.astype(bool)).mean():.3f} of {len(v)}" if len(v) else "-")
        rows.append(cells)
    return ["criterion (fraction failing)", *ctrls], rows


def _md_table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
            *("| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows)]


def _html_table(head: list[str], rows: list[list[str]]) -> str:
    esc = html.escape
    return ("<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in head) + "</tr>"
            + "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in rows) + "</table>")


def _rate(r) -> str:
    """The undetermined rate of a :func:`pass_rates` row with its Wilson interval."""
    return f"{r.undetermined_rate:.3f} [{r.undetermined_ci_low:.3f}, {r.undetermined_ci_high:.3f}]"


def _cell(v) -> str:
    if v is None:  # a verdict_reason missing from rows flown before it existed
        return ""
    if isinstance(v, float):
        return _fmt(v)
    return str(v)


def markdown(c, df: pd.DataFrame, plant: str, figures: dict[str, bytes]) -> str:
    """The campaign report in Markdown (figures in ``figures/``)."""
    paths = c.paths
    lines = [f"# Campaign {c.spec.name}", "", *([c.spec.description, ""] if c.spec.description else []),
             (f"{c.n_samples} samples of `{c.scenario_path}` on the **{plant}** plant ({c.spec.sampling} sampling, "
              f"seed {c.spec.seed}), {len(df)} runs."), ""]
    if not judged(df):
        lines += ["No verdicts recorded: a run counts as passing when its status is `ok`.", ""]
    lines += ["## Pass rate", "", "An undetermined run (no criterion failed, one could not be judged) is not a pass.",
              "", "| controller | passed | samples | pass rate | 95% CI (Wilson) | undetermined | undetermined rate "
              "(95% CI) | failed to fly |", "|---|---|---|---|---|---|---|---|"]
    for r in pass_rates(df).itertuples():
        lines.append(f"| {r.controller} | {r.passed} | {r.samples} | {r.pass_rate:.3f} | "
                     f"[{r.ci_low:.3f}, {r.ci_high:.3f}] | {r.undetermined} | {_rate(r)} | {r.failed_to_fly} |")
    lines += ["", "![pass rate](figures/pass_rate.png)", ""]
    if metric_columns(df):
        lines += ["## Metrics (median [5%, 95%])", "", *_md_table(*metric_summary(df)), ""]
        if "metrics" in figures:
            lines += ["![metrics](figures/metrics.png)", ""]
    if criteria_columns(df):
        lines += ["## Criteria", "", *_md_table(*criteria_summary(df)), ""]
    if paths:
        lines += ["## Verdict and cost against each dispersed parameter", ""]
        for i, p in enumerate(paths):
            lines += [f"### {p}", "", f"![{p}](figures/param_{i}.png)", ""]
    lines += ["## Worst samples", ""]
    cols = _worst_columns(df, paths)
    for ctrl, g in worst(df).items():
        lines += [f"### {ctrl}", "", "| " + " | ".join(cols) + " | re-fly |", "|" + "---|" * (len(cols) + 1)]
        for _, r in g.iterrows():
            cells = [_cell(r[k]).replace("|", "\\|") for k in cols]
            lines.append("| " + " | ".join(cells) + f" | `{refly_command(c.source, int(r['sample']), plant)}` |")
        lines.append("")
    return "\n".join(lines)


def html_page(c, df: pd.DataFrame, plant: str, figures: dict[str, bytes]) -> str:
    """The campaign report as one self-contained HTML page (figures embedded)."""
    esc = html.escape

    def img(name: str, alt: str) -> str:
        return (f'<img alt="{esc(alt)}" src="data:image/png;base64,{base64.b64encode(figures[name]).decode()}">'
                if name in figures else "")

    paths = c.paths
    body = [f"<h1>Campaign {esc(c.spec.name)}</h1><p>{esc(c.spec.description)}</p>",
            (f"<p>{c.n_samples} samples of <code>{esc(c.scenario_path)}</code> on the <b>{esc(plant)}</b> plant "
             f"({esc(c.spec.sampling)} sampling, seed {c.spec.seed}), {len(df)} runs.</p>")]
    if not judged(df):
        body.append("<p>No verdicts recorded: a run counts as passing when its status is <code>ok</code>.</p>")
    body.append("<h2>Pass rate</h2><p>An undetermined run (no criterion failed, one could not be judged) is not a "
                "pass.</p><table><tr><th>controller</th><th>passed</th><th>samples</th><th>pass rate</th>"
                "<th>95% CI (Wilson)</th><th>undetermined</th><th>undetermined rate (95% CI)</th>"
                "<th>failed to fly</th></tr>")
    for r in pass_rates(df).itertuples():
        cls = ' class="undetermined"' if r.undetermined else ""
        body.append(f"<tr><td>{esc(r.controller)}</td><td>{r.passed}</td><td>{r.samples}</td><td>{r.pass_rate:.3f}</td>"
                    f"<td>[{r.ci_low:.3f}, {r.ci_high:.3f}]</td><td{cls}>{r.undetermined}</td><td{cls}>{_rate(r)}</td>"
                    f"<td>{r.failed_to_fly}</td></tr>")
    body.append("</table>" + img("pass_rate", "pass rate"))
    if metric_columns(df):
        body.append("<h2>Metrics (median [5%, 95%])</h2>" + _html_table(*metric_summary(df))
                    + img("metrics", "metrics"))
    if criteria_columns(df):
        body.append("<h2>Criteria</h2>" + _html_table(*criteria_summary(df)))
    if paths:
        body.append("<h2>Verdict and cost against each dispersed parameter</h2>")
        for i, p in enumerate(paths):
            body.append(f"<h3>{esc(p)}</h3>" + img(f"param_{i}", p))
    body.append("<h2>Worst samples</h2>")
    cols = _worst_columns(df, paths)
    for ctrl, g in worst(df).items():
        body.append(f"<h3>{esc(ctrl)}</h3><table><tr>" + "".join(f"<th>{esc(k)}</th>" for k in cols)
                    + "<th>re-fly</th></tr>")
        for _, r in g.iterrows():
            body.append("<tr>" + "".join(f"<td>{esc(_cell(r[k]))}</td>" for k in cols)
                        + f"<td><code>{esc(refly_command(c.source, int(r['sample']), plant))}</code></td></tr>")
        body.append("</table>")
    style = ("body{font-family:sans-serif;max-width:80em;margin:auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:2px 6px;font-size:85%}img{max-width:100%}code{font-size:85%}"
             ".undetermined{background:#fff8e1}")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>Campaign {esc(c.spec.name)}</title>"
            f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n")


def write_report(out: Path, c, df: pd.DataFrame, plant: str) -> None:
    """Write ``report.md``, ``report.html`` and the figures into the campaign directory ``out`` (nothing for
    an empty table).
    """
    from harness.report.output import write_atomic

    if df.empty:
        return
    figures = _figures(df, c.paths)
    for name, data in figures.items():
        write_atomic(out / "figures" / f"{name}.png", data)
    write_atomic(out / "report.md", markdown(c, df, plant, figures).encode())
    write_atomic(out / "report.html", html_page(c, df, plant, figures).encode())
