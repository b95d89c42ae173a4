"""The envelope map of the open-loop fidelity report (``harness fidelity --model``): every quantity's
error over the (airspeed, altitude) grid as a heat map, and the verdict at every grid point.

Each quantity's panel colours a grid point by its difference analytic - JSBSim divided by its
tolerance (:data:`~harness.studies.fidelity.OPEN_LOOP_TOLERANCE`), signed, on a diverging scale
centred on 0: white is exact agreement, red the analytic model above JSBSim, blue below, and
|value| = 1 the limit (marked on the colour bar). The scale is clipped at
:data:`COLOUR_LIMIT` tolerances so a point far out does not wash out the rest; the printed value is
not clipped. Each cell carries that value, a pass (✓) or fail (✗) mark and the difference in the
quantity's units; a failing cell is framed. A point where a plant cannot trim is grey ("no trim").
The last panel is the verdict at every point, naming the quantities that fail there.

The compact table (:func:`summary_table`) is the same information as text: a row per grid point,
a column per quantity.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["COLOUR_LIMIT", "QUANTITY_LABEL", "envelope_map_figure", "grid_of", "ratio_grid", "summary_table",
           "verdict_grid"]

#: how each open-loop quantity is named on the map and in the compact table: (label, short label, unit)
QUANTITY_LABEL: dict[str, tuple[str, str, str]] = {
    "thrust_lbf": ("trim thrust", "thrust", "lbf"), "alpha_deg": ("trim alpha", "alpha", "deg"),
    "elevator_deg": ("trim elevator", "elevator", "deg"),
    "sp_wn_rad_s": ("short-period natural frequency", "sp wn", "rad/s"),
    "sp_zeta": ("short-period damping ratio", "sp zeta", ""),
    "ph_wn_rad_s": ("phugoid natural frequency", "ph wn", "rad/s"),
    "ph_zeta": ("phugoid damping ratio", "ph zeta", ""),
}
#: the colour scale's end, in tolerances: a point beyond it is drawn in the end colour, its value printed
COLOUR_LIMIT = 3.0
PASS_MARK, FAIL_MARK = "\u2713", "\u2717"


def grid_of(cases: list[dict]) -> tuple[list[float], list[float]]:
    """The grid's airspeeds and altitudes, each sorted ascending, from the cases."""
    return sorted({c["airspeed_fps"] for c in cases}), sorted({c["altitude_ft"] for c in cases})


def _index(cases: list[dict]):
    V, h = grid_of(cases)
    return V, h, {(c["altitude_ft"], c["airspeed_fps"]): c for c in cases}


def _row(case: dict, quantity: str) -> dict | None:
    return next((r for r in case.get("rows", ()) if r["quantity"] == quantity), None)


def ratio_grid(cases: list[dict], quantity: str) -> np.ndarray:
    """(altitudes x airspeeds) of a quantity's signed difference in tolerances; NaN where a plant did not
    trim (or the grid has no case)."""
    V, h, at = _index(cases)
    out = np.full((len(h), len(V)), np.nan)
    for i, alt in enumerate(h):
        for j, v in enumerate(V):
            r = _row(at[(alt, v)], quantity) if (alt, v) in at else None
            if r is not None and r.get("ratio") is not None:
                out[i, j] = r["ratio"]
    return out


def verdict_grid(cases: list[dict]) -> list[list[str]]:
    """(altitudes x airspeeds) of each point's verdict: "pass", "fail" ("fail" too where a plant did not
    trim), "" where the grid has no case."""
    V, h, at = _index(cases)
    return [[at[(alt, v)]["verdict"] if (alt, v) in at else "" for v in V] for alt in h]


def _failing(case: dict) -> list[str]:
    return [r["quantity"] for r in case.get("rows", ()) if r["verdict"] != "pass"]


def _sig(x: float | None) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:+.3g}" if abs(x) >= 1e-3 or x == 0 else f"{x:+.1e}"


def _ratio(x: float | None) -> str:
    """A difference in tolerances, two decimals ("+0.42", "-11.20"; "inf" beyond a zero tolerance)."""
    if x is None or math.isnan(x):
        return "-"
    return f"{x:+.2f}" if math.isfinite(x) else ("+inf" if x > 0 else "-inf")


def envelope_map_figure(cases: list[dict], quantities: list[str], model: str,
                        tolerances: dict[str, str] | None = None):
    """The envelope map: one heat map per quantity and the verdict map (module docstring); ``tolerances``
    names each quantity's tolerance in its panel's title ("2% of JSBSim")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch, Rectangle

    V, h, at = _index(cases)
    n = len(quantities) + 1
    ncols = 2
    nrows = math.ceil(n / ncols)
    cell_w, cell_h = max(0.95, 5.2 / max(len(V), 1)), 0.62
    fig, axes = plt.subplots(nrows, ncols, figsize=(ncols * (cell_w * len(V) + 1.6), nrows * (cell_h * len(h) + 1.1)
                                                     + 1.2), squeeze=False, layout="constrained")
    axes = axes.ravel()
    cmap = plt.get_cmap("RdBu_r").with_extremes(bad="#bdbdbd")
    mesh = None

    def frame(ax, title):
        ax.set_xticks(range(len(V)), [f"{v:g}" for v in V], fontsize=8)
        ax.set_yticks(range(len(h)), [f"{a:g}" for a in h], fontsize=8)
        ax.set_xlabel("true airspeed [ft/s]", fontsize=8)
        ax.set_ylabel("altitude [ft]", fontsize=8)
        ax.set_title(title, fontsize=9)
        ax.set_xlim(-0.5, len(V) - 0.5)
        ax.set_ylim(-0.5, len(h) - 0.5)

    for ax, q in zip(axes, quantities):
        label, _, unit = QUANTITY_LABEL.get(q, (q, q, ""))
        grid = ratio_grid(cases, q)
        mesh = ax.imshow(np.clip(grid, -COLOUR_LIMIT, COLOUR_LIMIT), cmap=cmap, vmin=-COLOUR_LIMIT,
                         vmax=COLOUR_LIMIT, origin="lower", aspect="auto")
        for i, alt in enumerate(h):
            for j, v in enumerate(V):
                case = at.get((alt, v))
                r = _row(case, q) if case else None
                if r is None:
                    ax.text(j, i, "no trim" if case else "", ha="center", va="center", fontsize=7, color="#424242")
                    continue
                ratio = grid[i, j]
                ok = r["verdict"] == "pass"
                dark = math.isfinite(ratio) and abs(ratio) > 0.6 * COLOUR_LIMIT
                ax.text(j, i + 0.1, f"{_ratio(ratio)} {PASS_MARK if ok else FAIL_MARK}", ha="center", va="center",
                        fontsize=8, fontweight="normal" if ok else "bold", color="white" if dark else "black")
                ax.text(j, i - 0.22, f"{_sig(r['difference'])} {unit}".strip(), ha="center", va="center",
                        fontsize=6, color="white" if dark else "#424242")
                if not ok:
                    ax.add_patch(Rectangle((j - 0.47, i - 0.47), 0.94, 0.94, fill=False, lw=1.6, ec="black"))
        tol = f"; tolerance {tolerances[q]}" if tolerances and q in tolerances else ""
        frame(ax, f"{label}{f' [{unit}]' if unit else ''}{tol}")

    ax = axes[len(quantities)]
    verdicts = verdict_grid(cases)
    code = np.array([[{"pass": 0, "fail": 1}.get(v, np.nan) if not (at.get((alt, V[j])) or {}).get("error")
                      else 2 for j, v in enumerate(row)] for alt, row in zip(h, verdicts)], dtype=float)
    ax.imshow(code, cmap=ListedColormap(["#a5d6a7", "#ef9a9a", "#bdbdbd"]), vmin=-0.5, vmax=2.5, origin="lower",
              aspect="auto")
    for i, alt in enumerate(h):
        for j, v in enumerate(V):
            case = at.get((alt, v))
            if case is None:
                continue
            bad = _failing(case)
            text = (f"{FAIL_MARK} no trim" if case.get("error") else
                    f"{PASS_MARK} pass" if case["verdict"] == "pass" else f"{FAIL_MARK} fail")
            ax.text(j, i + (0.12 if bad else 0), text, ha="center", va="center", fontsize=8,
                    fontweight="bold" if case["verdict"] != "pass" else "normal")
            if bad:
                names = [QUANTITY_LABEL.get(b, (b, b, ""))[1] for b in bad]
                lines = [", ".join(names[k:k + 2]) for k in range(0, len(names), 2)]
                ax.text(j, i - 0.2, "\n".join(lines), ha="center", va="center", fontsize=5.5, linespacing=0.95)
    frame(ax, "verdict at each grid point (failing quantities named)")
    ax.legend(handles=[Patch(color="#a5d6a7", label="pass: every quantity within tolerance"),
                       Patch(color="#ef9a9a", label="fail: a quantity over tolerance"),
                       Patch(color="#bdbdbd", label="fail: a plant cannot trim")],
              # below the x label: 0.5 in under the axes whatever its height (a grid of one altitude is short)
              loc="upper center", bbox_to_anchor=(0.5, -0.5 / (cell_h * len(h))), fontsize=7, ncol=2, frameon=False)
    for extra in axes[n:]:
        extra.set_visible(False)
    if mesh is not None:
        bar = fig.colorbar(mesh, ax=axes[:len(quantities)].tolist(), location="bottom", shrink=0.55, aspect=40,
                           extend="both", pad=0.02)
        bar.set_label(f"(analytic - JSBSim) / tolerance: within [-1, 1] passes (dashed); "
                      f"colours clipped at \u00b1{COLOUR_LIMIT:g}; grey: a plant cannot trim", fontsize=8)
        for s in (-1, 1):
            bar.ax.axvline(s, color="black", ls="--", lw=1.2)
        bar.ax.tick_params(labelsize=7)
    fig.suptitle(f"Envelope map of {model}: each cell the difference in tolerances ({PASS_MARK} within, "
                 f"{FAIL_MARK} over, framed) and in the quantity's units", fontsize=10)
    return fig


def summary_table(cases: list[dict], quantities: list[str]) -> tuple[list[str], list[list[object]], list[str],
                                                                        list[list[str]]]:
    """The compact table of the grid: (header, rows, row classes, cell classes). A row per grid point
    (airspeed, altitude, verdict; a note saying why where a plant cannot trim), a column per quantity: the
    difference analytic - JSBSim in the quantity's units, in brackets in tolerances, and the mark (✓ within,
    ✗ over)."""
    header = ["airspeed [ft/s]", "altitude [ft]", "verdict"]
    for q in quantities:
        _, short, unit = QUANTITY_LABEL.get(q, (q, q, ""))
        header.append(f"{short} [{unit}]" if unit else short)
    header.append("note")
    rows: list[list[object]] = []
    classes: list[str] = []
    cells: list[list[str]] = []
    for c in sorted(cases, key=lambda c: (c["altitude_ft"], c["airspeed_fps"])):
        row: list[object] = [f"{c['airspeed_fps']:g}", f"{c['altitude_ft']:g}", c["verdict"]]
        cls = ["", "", c["verdict"]]
        for q in quantities:
            r = _row(c, q)
            if r is None:
                row.append("no trim")
                cls.append("fail")
                continue
            ok = r["verdict"] == "pass"
            ratio = r.get("ratio")
            row.append(f"{_sig(r['difference'])} ({_ratio(ratio)}) {PASS_MARK if ok else FAIL_MARK}")
            cls.append("" if ok else "fail")
        row.append(c.get("error") or "")
        rows.append(row)
        classes.append("")
        cells.append(cls)
    return header, rows, classes, cells
