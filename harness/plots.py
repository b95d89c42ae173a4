"""PNG plots of a scenario's runs: states, controls, and controller telemetry (gains,
adaptive weights), with the controllers overlaid."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .run import ScenarioOutcome  # noqa: E402

# (channel, axis label, command channel drawn dotted per controller, reference drawn once)
STATE_PANELS = (("U_fps", "U [ft/s]", None, "U_ref_fps"), ("W_fps", "W [ft/s]", None, None),
                ("Q_dps", "Q [deg/s]", None, None), ("theta_deg", "theta [deg]", None, "theta_ref_deg"))
CONTROL_PANELS = (("elevator_deg", "elevator [deg]", "elevator_cmd_deg", None),
                  ("thrust_lbf", "thrust [lbf]", "thrust_cmd_lbf", None))


def _panels(outcome: ScenarioOutcome, panels, title: str, path: Path) -> None:
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.2 * len(panels)), sharex=True, squeeze=False)
    # one colour per controller in every panel, whichever panels it appears in
    colour = {r.controller: f"C{i % 10}" for i, r in enumerate(outcome.runs)}
    for ax, (key, label, cmd, ref) in zip(axes[:, 0], panels):
        for r in outcome.runs:
            series = r.channels.get(key, r.telemetry.get(key))
            if series is None:
                continue
            ax.plot(r.t, series, lw=1.2, color=colour[r.controller])
            if cmd:
                ax.plot(r.t, r.channels[cmd], lw=0.6, ls=":", color=colour[r.controller])
        r0 = next((r for r in outcome.runs if ref in r.channels), None) if ref else None
        if r0 is not None:
            ax.plot(r0.t, r0.channels[ref], "k--", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], color=c, lw=1.2, label=name) for name, c in colour.items()]
    if any(ref for *_, ref in panels):
        handles.append(plt.Line2D([], [], color="k", ls="--", lw=0.8, label="command"))
    axes[0, 0].legend(handles=handles, fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{outcome.scenario.name}: {title}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_outcome(outcome: ScenarioOutcome, out_dir: Path) -> list[Path]:
    paths = [out_dir / "states.png", out_dir / "controls.png"]
    _panels(outcome, STATE_PANELS, "states", paths[0])
    _panels(outcome, CONTROL_PANELS, "controls (dotted: command)", paths[1])
    names = sorted({n for r in outcome.runs for n in r.telemetry})
    if names:
        paths.append(out_dir / "telemetry.png")
        _panels(outcome, tuple((n, n, None, None) for n in names), "gains and adaptive weights", paths[-1])
    return paths
