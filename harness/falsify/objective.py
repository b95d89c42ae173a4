"""The robustness of a flown sample: its smallest criterion margin, normalised by the criterion's limit.

Every evaluated criterion of every controller the sample flew has a margin in its metric's units, positive
when the limit is met (:mod:`harness.judge.verdicts`). Divided by the size of the bound it is nearest to
(:func:`harness.judge.verdicts.normalised_margin`), margins compare across criteria: 0.3 is 30% of the limit
left, -0.1 is 10% beyond it. The sample's robustness is the smallest of them (``--criterion NAME``: of that
criterion alone), and the search minimises it: a sample fails, and falsifies the campaign, when it is below 0,
exactly when ``harness run`` gives a controller the verdict ``fail`` (with ``--criterion``: fails that criterion).

Outcomes without a continuous margin map to stated values:

- a run that did not end ``ok`` (diverged, or its controller raised), a failing criterion whose metric is
  undefined (a response that never settled: NaN) and a failing discrete criterion (a flag, a level):
  :data:`PENALTY`, -1, as far beyond the limit as the limit itself;
- a criterion that passed without a margin (an infinite gain margin, a discrete criterion), or one not judged
  (waived, undetermined, calm-air criteria in turbulence): left out;
- a sample with nothing left to score: :data:`UNMEASURED`, +1 (as far from failing as a metric at 0 under a
  ``max`` limit);
- a sample that could not be flown at all (its trim fails at the dispersed condition, its worker died): not a
  failure of the controllers, scored :data:`UNMEASURED` and reported as not flown.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["ALL", "PENALTY", "Robustness", "UNMEASURED", "criterion_names", "robustness"]

#: the normalised margin of a discrete failure (module docstring)
PENALTY = -1.0
#: the robustness of a sample with no margin to score, or one that could not be flown
UNMEASURED = 1.0
#: ``--criterion all``: every criterion counts
ALL = "all"

_PASSED, _MARGIN = ".passed", ".margin_nd"


@dataclass(frozen=True)
class Robustness:
    """The score of one flown sample: ``margin`` (the objective), whether it fails, and where."""

    margin: float
    falsified: bool
    controller: str | None = None  # the run with the smallest margin
    criterion: str | None = None  # its criterion ("status" for a run that did not end ok)
    discrete: bool = False  # ``margin`` is a stated value, not a measured one
    flown: bool = True
    verdicts: tuple[tuple[str, str], ...] = ()  # (controller, verdict) of every run
    reason: str = ""  # the first failing criterion of a failing run, or why the sample did not fly


def criterion_names(row: dict) -> list[str]:
    """The criteria evaluated on a run's row (``criteria.NAME.passed`` columns), in order."""
    return [k[len("criteria."):-len(_PASSED)] for k in row if k.startswith("criteria.") and k.endswith(_PASSED)]


def _flown(rows: Sequence[dict]) -> bool:
    """Whether the sample flew: a sample the flyer could not fly has rows without a single metric."""
    return any(any(k.startswith("metrics.") for k in r) for r in rows)


def _num(v) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def robustness(rows: Sequence[dict], criterion: str = ALL) -> Robustness:
    """The robustness of one sample from its campaign rows (one per controller; module docstring)."""
    verdicts = tuple((str(r.get("controller")), str(r.get("verdict"))) for r in rows)
    if not rows or not _flown(rows):
        why = next((r.get("reason") for r in rows if r.get("reason")), "") or "no rows"
        return Robustness(UNMEASURED, False, discrete=True, flown=False, verdicts=verdicts, reason=str(why))
    best: tuple[float, str | None, str | None, bool] = (math.inf, None, None, True)
    failed, reason = False, ""
    for r in rows:
        ctrl = str(r.get("controller"))
        scored: list[tuple[float, str, bool]] = []
        if r.get("status") != "ok" and criterion == ALL:
            scored.append((PENALTY, "status", True))
        for name in criterion_names(r) if criterion == ALL else [criterion]:
            passed = r.get(f"criteria.{name}{_PASSED}")
            margin = _num(r.get(f"criteria.{name}{_MARGIN}"))
            if passed is None or (isinstance(passed, float) and math.isnan(passed)):
                continue
            if not bool(passed):
                scored.append((margin, name, False) if margin is not None else (PENALTY, name, True))
            elif margin is not None:
                scored.append((margin, name, False))
        for m, name, discrete in scored:
            if (m, not discrete) < (best[0], not best[3]):
                best = (m, ctrl, name, discrete)
        run_failed = r.get("verdict") == "fail" if criterion == ALL else any(m < 0 for m, _, _ in scored)
        if run_failed and not failed:
            failed, reason = True, f"{ctrl}: {r.get('verdict_reason') or r.get('reason') or 'fail'}"
    if best[1] is None:
        return Robustness(UNMEASURED, failed, discrete=True, verdicts=verdicts, reason=reason)
    return Robustness(best[0], failed, best[1], best[2], best[3], verdicts=verdicts, reason=reason)
