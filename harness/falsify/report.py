"""What ``harness falsify`` writes: the counterexample and its shrunk version as scenarios, ``falsify.json``
and a self-contained ``report.html`` (margin against simulations, the parameters, the time series).

Files (all in the staged output directory, which replaces ``--out`` whole or not at all):

- ``counterexample.yaml``: the first failing sample (with ``--worst``, the worst), a scenario ``harness run``
  flies to the same failure; ``counterexample_shrunk.yaml`` beside it (:mod:`harness.falsify.shrink`);
  without a failure, ``closest.yaml``: the sample of the smallest margin;
- ``falsify.json``: ``falsified``, ``simulations_to_first_failure``, ``best_margin``, ``counterexample`` (and
  ``shrunk``, ``closest``, the space, the penalties, every simulation's values and margin, the executor);
- ``report.html`` with ``margin.png``, ``counterexample.png`` and ``shrunk.png`` embedded (also written).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from harness.campaign.report import field_label
from harness.campaign.runner import pinned, write_sample
from harness.falsify.objective import PENALTY, UNMEASURED
from harness.falsify.search import Evaluation, Search
from harness.falsify.space import Candidates

__all__ = ["SCENARIOS", "summary", "write_report"]

#: the scenario files, by role
SCENARIOS = {"counterexample": "counterexample.yaml", "shrunk": "counterexample_shrunk.yaml",
             "closest": "closest.yaml"}


def _num(v: Any) -> Any:
    return v if not isinstance(v, float) or math.isfinite(v) else None


def _evaluation(s: Search, e: Evaluation | None, role: str) -> dict | None:
    if e is None:
        return None
    r = e.robustness
    searched = s.space.searched(e.values)
    return {"simulation": e.simulation, "phase": e.phase, "scenario": SCENARIOS[role], "margin": _num(r.margin),
            "margin_is_penalty": r.discrete, "falsified": r.falsified, "controller": r.controller,
            "criterion": r.criterion, "reason": r.reason, "verdicts": dict(r.verdicts), "values": searched,
            "moved": [v.path for v in s.space.variables if v.moved(e.values[v.path]) > 0],
            "moved_fraction": {v.path: v.moved(e.values[v.path]) for v in s.space.variables},
            # the point in the campaign's own schema: the campaign with its paths pinned (harness campaign flies it)
            "campaign": pinned(s.campaign, e.values).spec.model_dump(mode="json", exclude_unset=True)}


def summary(s: Search) -> dict:
    """The content of ``falsify.json`` (module docstring)."""
    ff = s.first_failure
    return {
        "tool": "harness falsify", "campaign": s.campaign.spec.name, "file": s.campaign.source, "plant": s.plant,
        "controllers": s.campaign.controllers, "method": s.method, "seed": s.seed, "budget": s.budget,
        "batch": s.batch, "criterion": s.criterion, "worst": s.worst,
        "falsified": s.falsified,
        "simulations_to_first_failure": ff.simulation if ff is not None else None,
        "simulations": s.simulations, "shrink_simulations": s.shrink_simulations,
        "best_margin": _num(s.closest.margin) if s.closest is not None else None,
        "counterexample": _evaluation(s, s.counterexample, "counterexample"),
        "shrunk": _evaluation(s, s.shrunk, "shrunk"),
        "closest": _evaluation(s, s.closest, "closest") if s.counterexample is None else None,
        "nominal": s.space.searched(s.space.nominal()),
        "space": [{"path": v.path, "kind": v.kind, "low": _num(v.low), "high": _num(v.high),
                   "choices": list(v.choices) or None, "nominal": v.nominal, "source": v.source}
                  for v in s.space.variables],
        "held": s.space.held,
        "objective": {"what": "the smallest criterion margin over the campaign's controllers, each divided by the "
                              "size of its nearest bound (negative: fails)",
                      "penalty": PENALTY, "penalty_for": "a run not ok, an undefined or discrete failing criterion",
                      "unmeasured": UNMEASURED,
                      "unmeasured_for": "a sample with no margin to score, or one that could not be flown"},
        "history": [{"simulation": e.simulation, "phase": e.phase, "margin": _num(e.margin),
                     "falsified": e.robustness.falsified, "flown": e.robustness.flown,
                     "controller": e.robustness.controller, "criterion": e.robustness.criterion,
                     "values": s.space.searched(e.values)} for e in s.history],
        "executor": s.executor, "wall_s": s.wall_s,
    }


def _export(s: Search, e: Evaluation, dest: Path) -> Path:
    cands = Candidates.of(s.campaign, [e.values], e.simulation)
    return write_sample(cands, e.simulation, dest, s.plant)


def _margin_figure(s: Search) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from harness.report.htmlpage import figure_png

    fig, ax = plt.subplots(figsize=(8, 4))
    for phase, colour, label in (("search", "#1f77b4", f"search ({s.method})"), ("shrink", "#ff7f0e", "shrinking")):
        es = [e for e in s.history if e.phase == phase]
        if es:
            ax.scatter([e.simulation for e in es], [e.margin for e in es], s=14, color=colour, label=label,
                       zorder=3)
    search = [e for e in s.history if e.phase == "search"]
    if search:
        ax.step(np.arange(1, len(search) + 1), np.minimum.accumulate([e.margin for e in search]), where="post",
                color="k", lw=1, label="smallest so far")
    ax.axhline(0.0, color="#c00000", lw=0.9, ls="--", label="fails below 0")
    if s.first_failure is not None:
        ax.axvline(s.first_failure.simulation, color="#c00000", lw=0.7, ls=":",
                   label=f"first failure (simulation {s.first_failure.simulation})")
    margins = [e.margin for e in s.history]
    if margins and min(margins) < -2:  # a penalty or a far failure would flatten the rest
        ax.set_yscale("symlog", linthresh=0.1)
    ax.set_xlabel("simulation")
    ax.set_ylabel("smallest criterion margin / limit [-]")
    ax.set_title(f"{s.campaign.spec.name}: {s.method}, seed {s.seed}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return figure_png(fig)


def _response(s: Search, e: Evaluation, path: Path) -> tuple[bytes, Any]:
    from harness.report.plots import plot_response
    from harness.run import run_scenario

    cands = Candidates.of(s.campaign, [e.values], e.simulation)
    outcome = run_scenario(cands.scenario(e.simulation, s.plant), s.plant)
    plot_response(outcome, path)
    return path.read_bytes(), outcome


def write_report(out: Path, s: Search) -> list[Path]:
    """Write every file of the module docstring into ``out`` (a staging directory); returns them."""
    from harness.report.htmlpage import esc, img, page, table
    from harness.report.output import strict_json, write_atomic

    written: list[Path] = []
    doc = summary(s)
    roles = [("counterexample", s.counterexample), ("shrunk", s.shrunk)] if s.counterexample is not None \
        else [("closest", s.closest)] if s.closest is not None else []
    for role, e in roles:
        written.append(_export(s, e, out / SCENARIOS[role]))
    figures: dict[str, bytes] = {}
    verdicts: dict[str, str] = {}
    for role, e in roles:
        png, outcome = _response(s, e, out / f"{role}.png")
        written.append(out / f"{role}.png")
        figures[role] = png
        verdicts[role] = ", ".join(f"{r.controller}: {r.verdict}" + (f" ({r.verdict_reason})" if r.verdict_reason
                                                                      else "") for r in outcome.runs)
    doc["replayed"] = verdicts  # each exported scenario flown again in this process, as `harness run` flies it
    write_atomic(out / "falsify.json", strict_json(doc).encode())
    written.append(out / "falsify.json")
    margin_png = _margin_figure(s)
    write_atomic(out / "margin.png", margin_png)
    written.append(out / "margin.png")

    ff = s.first_failure
    head = (f"<h1>harness falsify: {esc(s.campaign.spec.name)}</h1>"
            f"<p>campaign <code>{esc(s.campaign.source)}</code>, plant {esc(s.plant)}, controllers "
            f"{esc(', '.join(s.campaign.controllers))}; method <b>{esc(s.method)}</b>, seed {s.seed}, budget "
            f"{s.budget}, criterion {esc(s.criterion)}{', worst case' if s.worst else ''}.</p>")
    if ff is not None:
        verdict = (f"<p class='fail'><b>Falsified</b> at simulation {ff.simulation} of {s.simulations} flown: "
                   f"{esc(ff.robustness.reason)}; smallest margin {s.closest.margin:.4g} "
                   f"({esc(s.closest.robustness.controller)}, {esc(s.closest.robustness.criterion)}). "
                   f"Shrinking flew {s.shrink_simulations} more.</p>")
    else:
        c = s.closest
        verdict = (f"<p class='pass'><b>Not falsified</b> in {s.simulations} simulations; the closest sample "
                   f"(simulation {c.simulation if c else '-'}) kept a margin of "
                   f"{c.margin if c else float('nan'):.4g} ({esc(c.robustness.controller if c else '-')}, "
                   f"{esc(c.robustness.criterion if c else '-')}).</p>")
    how = ("<p>The margin of a sample is the smallest of its criteria's margins over every controller it flew, "
           "each divided by the size of the limit it is nearest to: 0.2 is a fifth of the limit left, below 0 "
           f"fails. A run that did not end ok and a failing criterion without a measured margin count "
           f"{PENALTY:g}; a sample that could not be flown counts {UNMEASURED:g}.</p>")
    shown = [e for _, e in roles]
    rows = []
    for v in s.space.variables:
        box = f"[{v.low:.6g}, {v.high:.6g}]" if v.kind == "box" else ", ".join(map(repr, v.choices))
        label, unit, _ = field_label(s.campaign.base, v.path)
        rows.append([label, unit, v.path, box, _fmt(v.nominal)] + [_fmt(e.values[v.path]) for e in shown])
    cols = ["parameter", "unit", "path", "search space", "nominal"] + [r for r, _ in roles]
    cells = [[""] * 5 + ["warn" if v.moved(e.values[v.path]) > 0 else "" for e in shown] for v in s.space.variables]
    params = table(cols, rows, cell_classes=cells)
    summary_rows = [[role, e.simulation, f"{e.margin:.4g}", e.robustness.controller or "-",
                     e.robustness.criterion or "-", len(doc[role]["moved"]) if doc.get(role) else "-",
                     SCENARIOS[role], verdicts.get(role, "")] for role, e in roles]
    cases = table(["case", "simulation", "margin", "controller", "criterion", "parameters moved", "scenario",
                   "flown again"], summary_rows, classes=["fail" if e.robustness.falsified else "pass"
                                                         for _, e in roles])
    body = [head, verdict, how, "<h2>Margin against simulations</h2>", img(margin_png, "margin against simulations"),
            "<h2>The cases</h2>", cases, "<p>Moved parameters are shaded. Fly a case with <code>harness run "
            "DIR/counterexample.yaml</code>.</p>", params]
    for role, _ in roles:
        body += [f"<h2>Time series: {esc(role)}</h2>", img(figures[role], f"time series of the {role}")]
    write_atomic(out / "report.html", page(f"falsify {s.campaign.spec.name}", body).encode())
    written.append(out / "report.html")
    return written


def _fmt(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else repr(v)
