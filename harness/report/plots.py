"""PNG plots of a scenario's runs, controllers overlaid.

``response.png`` is the paper's layout: U, theta, elevator and thrust (the four histories
the paper plots together) with W and Q below them. Commands are dashed black, each
controller's elevator and thrust commands dotted in its colour; command steps are grey
dotted verticals and failure onsets red dashed ones. Axes are scaled to the responses:
a command that leaves the axis (a +-75 deg elevator command behind a rate limiter) is
drawn clipped, and the panel says how far it went. ``telemetry.png`` holds the
controllers' gains and adaptive weights, each axis labelled with its quantity and unit
(:func:`telemetry_label`); a signal that is zero throughout every run (no gain change rejected)
gets no panel, and the figure names what it left out. Each controller has the same colour in every
figure of every scenario; the legend gives each run's verdict.
"""
from __future__ import annotations

import math
import textwrap
import zlib
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from harness.run import ScenarioOutcome

__all__ = ["COLOURS", "DPI", "FIGURES", "MAX_POINTS", "RESPONSE_PANELS", "TELEMETRY_LABELS", "colour", "empty_signals",
           "in_panel_order", "pitch_rate_feedback", "plot_figure", "plot_outcome", "plot_response", "plot_telemetry",
           "telemetry_figure", "telemetry_label", "telemetry_quantity"]

DPI = 150
#: figures plot_outcome writes (PNG stems), for the reports that embed them
FIGURES = ("response", "telemetry")
#: fixed colours, so a controller looks the same in every figure; others get one from their name
COLOURS = {"ndi": "#1f77b4", "ndi+abc": "#17becf", "snac": "#2ca02c", "lqr": "#7f7f7f",
           "snac_ndi": "#d62728", "snac_ndi+abc": "#ff7f0e", "snac_ndi_sensed": "#9467bd",
           "snac_ndi_sensed+abc": "#e377c2"}
_SPARE = ("#8c564b", "#bcbd22", "#393b79", "#637939", "#843c39", "#7b4173")
MAX_POINTS = 1500  # per trace; longer traces keep each bucket's min and max, so peaks survive

# (channel, axis label, the controller's command drawn dotted, the reference drawn dashed)
RESPONSE_PANELS = (("U_fps", "U [ft/s]", None, "U_ref_fps"), ("theta_deg", "theta [deg]", None, "theta_ref_deg"),
                   ("elevator_deg", "elevator [deg]", "elevator_cmd_deg", None),
                   ("thrust_lbf", "thrust [lbf]", "thrust_cmd_lbf", None),
                   ("W_fps", "W [ft/s]", None, None), ("Q_dps", "Q [deg/s]", None, None))

#: controller telemetry (controllers/*.py ``telemetry_names``) -> (what it is, unit). The gains act on the
#: normalised states of Eqs. 3-5 (dimensionless) with time in seconds: x1' = -ku e1 (Eq. 20) makes ku 1/s,
#: ktheta multiplies e2 in a second derivative, 1/s^2; kq's unit depends on what it multiplies (telemetry_label)
TELEMETRY_LABELS: dict[str, tuple[str, str]] = {
    "ku": ("ku, velocity gain", "1/s"), "kq": ("kq, pitch-rate gain", "1/s^2"),
    "ktheta": ("ktheta, pitch gain", "1/s^2"), "gain_rejections": ("gain changes rejected", "count"),
    "model_x1": ("reference model x1 = u/U_max", "-"), "model_x4": ("reference model x4 = theta/theta_max", "-"),
    "abc_w_velocity": ("ABC weight, velocity", "ft/s^2"), "abc_w_pitch": ("ABC weight, pitch", "deg/s^2"),
    "abc_e_velocity": ("ABC model error, velocity", "ft/s^2"), "abc_e_pitch": ("ABC model error, pitch", "deg/s^2"),
    **{f"lambda{i}": (f"SNAC costate lambda{i}", "-") for i in range(1, 5)},
}


def pitch_rate_feedback(sc: object) -> str:
    """The scenario's ``ndi.pitch_rate_feedback`` ("eq34" when it has none): what kq's unit depends on."""
    return getattr(getattr(sc, "ndi", None), "pitch_rate_feedback", "eq34")


def telemetry_quantity(name: str, pitch_rate_feedback: str = "eq34") -> tuple[str, str]:
    """Telemetry signal ``name``'s (quantity, unit): ("ku, velocity gain", "1/s"); an unknown name as itself
    with "?". ``pitch_rate_feedback`` (the scenario's ``ndi.pitch_rate_feedback``) sets kq's unit: on
    x3 = Q/Q_max (Eq. 34) 1/s^2, on dy2/dt = Q/theta_max (Eq. 23) 1/s."""
    what, unit = TELEMETRY_LABELS.get(name, (name, "?"))
    if name == "kq" and pitch_rate_feedback == "eq23":
        unit = "1/s"
    return what, unit


def telemetry_label(name: str, pitch_rate_feedback: str = "eq34") -> str:
    """The axis label of telemetry signal ``name``: "ku, velocity gain [1/s]" (:func:`telemetry_quantity`)."""
    what, unit = telemetry_quantity(name, pitch_rate_feedback)
    return f"{what} [{unit}]"


def in_panel_order(names: Iterable[str]) -> list[str]:
    """Telemetry signals in the order their panels are drawn: as :data:`TELEMETRY_LABELS` lists them (gains,
    reference model, then the bias corrector), unknown names last, alphabetically."""
    order = list(TELEMETRY_LABELS)
    return sorted(names, key=lambda n: (order.index(n) if n in order else len(order), n))


def empty_signals(outcome: ScenarioOutcome) -> list[str]:
    """The telemetry signals that are zero (or NaN) throughout every run: a panel of them shows nothing."""
    names = sorted({n for r in outcome.runs for n in r.telemetry})
    out = []
    for n in names:
        series = [np.asarray(r.telemetry[n], dtype=float) for r in outcome.runs if n in r.telemetry and len(r.t)]
        if all(not np.any(np.nan_to_num(s, nan=0.0)) for s in series):
            out.append(n)
    return out


def colour(controller: str) -> str:
    """The controller's colour; ``"ndi (jsbsim)"`` is coloured as ``ndi``."""
    base = controller.split(" (", 1)[0]
    return COLOURS.get(base) or _SPARE[zlib.crc32(base.encode()) % len(_SPARE)]


def _style(controller: str) -> str:
    return "--" if controller.endswith("(jsbsim)") else "-"


def _decimate(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = len(t)
    if n <= MAX_POINTS:
        return t, y
    k = math.ceil(n / (MAX_POINTS // 2))
    m = n // k * k
    tb, yb = t[:m].reshape(-1, k), y[:m].reshape(-1, k)
    lo, hi = np.nanargmin(np.where(np.isnan(yb), np.inf, yb), 1), np.nanargmax(np.where(np.isnan(yb), -np.inf, yb), 1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(len(tb))
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return np.concatenate([tt, t[m:]]), np.concatenate([yy, y[m:]])


def _limits(series: list[np.ndarray], floor: float) -> tuple[float, float] | None:
    vals = [s[np.isfinite(s)] for s in series if s is not None and len(s)]
    vals = [v for v in vals if len(v)]
    if not vals:
        return None
    lo, hi = min(float(v.min()) for v in vals), max(float(v.max()) for v in vals)
    pad = max(0.08 * (hi - lo), 0.5 * floor)
    return lo - pad, hi + pad


def _events(ax, outcome: ScenarioOutcome, label: bool) -> None:
    """Commands (grey dotted) and failure onsets (red dashed); labels close in time are stacked."""
    sc = outcome.scenario
    events = []
    for c in sc.commands:
        unit = "ft/s" if c.channel == "U" else "deg"
        events.append((c.time_s, ":", "0.45", "0.3", f"{c.channel} {c.size:+g} {unit}"))
    for f in sc.failures:
        factor = getattr(f, "factor", None)  # not every kind has one (elevator_stuck, engine_out, ...)
        events.append((f.after_s, "--", "#c00000", "#c00000", f.kind if factor is None else f"{f.kind} x{factor:g}"))
    near = 0.12 * sc.duration_s  # labels this close in time would overlap at 7 pt
    last_t, level = -float("inf"), 0
    for t, ls, line_colour, text_colour, text in sorted(events, key=lambda e: e[0]):
        ax.axvline(t, color=line_colour, ls=ls, lw=0.9, zorder=0)
        if label:
            level = (level + 1) % 3 if t - last_t < near else 0
            last_t = t
            ax.annotate(text, (t, 1.0), xycoords=("data", "axes fraction"), xytext=(2, 2 + 8 * level),
                        textcoords="offset points", fontsize=7, color=text_colour)


def _legend(fig, outcome: ScenarioOutcome, extra: list) -> None:
    import matplotlib.pyplot as plt

    handles = [plt.Line2D([], [], color=colour(r.controller), ls=_style(r.controller), lw=1.4,
                          label=f"{r.controller} ({r.verdict})" if r.verdict else r.controller) for r in outcome.runs]
    fig.legend(handles=handles + extra, loc="lower center", bbox_to_anchor=(0.5, 0.0),
               ncol=min(4, len(handles) + len(extra)), fontsize=8, frameon=False)


def plot_response(outcome: ScenarioOutcome, path: Path) -> Path:
    """The paper's layout (module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in outcome.runs if len(r.t)]
    fig, axes = plt.subplots(3, 2, figsize=(11, 8.2), sharex=True)
    # fixed margins: a layout engine would cost more than the rest of the figure
    fig.subplots_adjust(left=0.07, right=0.985, top=0.94, bottom=0.13, hspace=0.12, wspace=0.17)
    floors = {"U_fps": 0.5, "theta_deg": 0.05, "elevator_deg": 0.1, "thrust_lbf": 5.0, "W_fps": 0.2, "Q_dps": 0.05}
    for ax, (key, label, cmd, ref) in zip(axes.ravel(), RESPONSE_PANELS):
        shown = [r.channels[key] for r in runs if key in r.channels]
        if ref:
            shown += [r.channels[ref] for r in runs if ref in r.channels][:1]
        lim = _limits(shown, floors[key])
        beyond = []
        for r in runs:
            if key not in r.channels:
                continue
            ax.plot(*_decimate(r.t, r.channels[key]), lw=1.2, color=colour(r.controller), ls=_style(r.controller))
            if cmd and cmd in r.channels:
                ax.plot(*_decimate(r.t, r.channels[cmd]), lw=0.7, ls=":", color=colour(r.controller))
                c = r.channels[cmd][np.isfinite(r.channels[cmd])]
                if lim and len(c) and (c.min() < lim[0] or c.max() > lim[1]):
                    beyond.append(f"{r.controller}: {c.min():.3g} to {c.max():.3g}")
        r0 = next((r for r in runs if ref in r.channels), None) if ref else None
        if r0 is not None:
            ax.plot(*_decimate(r0.t, r0.channels[ref]), "k--", lw=0.8)
        if lim:
            ax.set_ylim(*lim)
        if beyond:
            ax.text(0.99, 0.03, "command off scale, clipped: " + "; ".join(beyond), transform=ax.transAxes,
                    ha="right", va="bottom", fontsize=6.5, color="0.25",
                    bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
        _events(ax, outcome, label=key in ("U_fps", "theta_deg"))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    extra = [plt.Line2D([], [], color="k", ls="--", lw=0.8, label="reference"),
             plt.Line2D([], [], color="0.3", ls=":", lw=0.8, label="actuator command (dotted)")]
    if outcome.scenario.failures:
        extra.append(plt.Line2D([], [], color="#c00000", ls="--", lw=0.9, label="failure onset"))
    _legend(fig, outcome, extra)
    sc = outcome.scenario
    fig.suptitle(f"{sc.name} ({runs[0].plant if runs else sc.plant} plant)", fontsize=11, y=0.99)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def plot_telemetry(outcome: ScenarioOutcome, path: Path) -> Path | None:
    """Controller internals (gains, rejections, reference model, bias weights), one panel each, written to
    ``path``; None (nothing written) when no signal has content."""
    import matplotlib.pyplot as plt

    fig = telemetry_figure(outcome)
    if fig is None:
        return None
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def telemetry_figure(outcome: ScenarioOutcome):
    """The figure of :func:`plot_telemetry` (a panel per signal with content, labelled by
    :func:`telemetry_label`; the empty ones named beneath), or None when no signal has content."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    empty = empty_signals(outcome)
    names = in_panel_order({n for r in outcome.runs for n in r.telemetry} - set(empty))
    if not names:
        return None
    prf = pitch_rate_feedback(outcome.scenario)
    ncol = 2 if len(names) > 3 else 1
    nrow = math.ceil(len(names) / ncol)
    height = 1.7 * nrow + 1.3 + (0.2 if empty else 0.0)
    fig, axes = plt.subplots(nrow, ncol, figsize=(11 if ncol == 2 else 8, height), sharex=True, squeeze=False)
    fig.subplots_adjust(left=0.09, right=0.985, top=1 - 0.45 / height, bottom=1.05 / height, hspace=0.15,
                        wspace=0.22)
    for ax, name in zip(axes.ravel(), names):
        for r in outcome.runs:
            if name in r.telemetry and len(r.t):
                ax.plot(*_decimate(r.t, r.telemetry[name]), lw=1.1, color=colour(r.controller),
                        ls=_style(r.controller))
        _events(ax, outcome, label=False)
        # two lines at most: the label must fit beside a 1.7 in panel
        ax.set_ylabel(textwrap.fill(telemetry_label(name, prf), 24), fontsize=7.5)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(names):]:
        ax.set_visible(False)
    for i, ax in enumerate(axes.ravel()[:len(names)]):  # the lowest panel of each column carries the time axis
        if i + ncol >= len(names):
            ax.set_xlabel("time [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
    _legend(fig, outcome, [])
    fig.suptitle(f"{outcome.scenario.name}: gains and adaptive weights", fontsize=11, y=1 - 0.1 / height)
    if empty:
        fig.text(0.5, 0.55 / height, "not drawn, zero throughout every run: " + ", ".join(empty), ha="center",
                 fontsize=7.5, color="0.3")
    return fig


def plot_figure(outcome: ScenarioOutcome, out_dir: Path, name: str) -> Path | None:
    """Write figure ``name`` of :data:`FIGURES` into ``out_dir`` as ``NAME.png``; its path, or None when it has
    nothing to draw (the telemetry of runs without any)."""
    draw = {"response": plot_response, "telemetry": plot_telemetry}[name]
    return draw(outcome, Path(out_dir) / f"{name}.png")


def plot_outcome(outcome: ScenarioOutcome, out_dir: Path) -> list[Path]:
    """Write :data:`FIGURES` into ``out_dir``; the paths written."""
    return [p for p in (plot_figure(outcome, out_dir, name) for name in FIGURES) if p is not None]
