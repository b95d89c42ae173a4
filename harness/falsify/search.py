"""The falsification search: candidates from an optimiser, flown as campaign samples through the campaign
executors (this process, a process pool or a dask cluster: :class:`harness.campaign.runner.Executor`), scored
(:mod:`harness.falsify.objective`) and told back, until the first failing sample (or, with ``worst``, the
whole budget for the worst one); then the counterexample is shrunk (:mod:`harness.falsify.shrink`).

Simulations are numbered from 1 in the order the optimiser proposed them; a generation flies at once, and
when it holds the first failure the search ends with it: ``simulations_to_first_failure`` is the failing
sample's number (what a sequential search would have needed), ``simulations`` what was flown.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from harness.campaign.runner import Campaign, CampaignError, Executor, pinned
from harness.falsify.objective import ALL, Robustness, robustness
from harness.falsify.optimisers import make_optimiser
from harness.falsify.shrink import shrink
from harness.falsify.space import Candidates, SearchSpace, search_space

__all__ = ["DEFAULT_SHRINK_BUDGET", "Evaluation", "Search", "check_criterion", "falsify", "restrict"]

#: simulations the shrinking may fly by default
DEFAULT_SHRINK_BUDGET = 40


@dataclass(frozen=True)
class Evaluation:
    """One simulation of the search: its number (from 1), phase (``search`` or ``shrink``), values and robustness."""

    simulation: int
    phase: str
    values: dict[str, Any]
    robustness: Robustness

    @property
    def margin(self) -> float:
        """The sample's robustness: its smallest normalised criterion margin (negative: it fails)."""
        return self.robustness.margin


@dataclass
class Search:
    """What :func:`falsify` found (falsify.json is written from it: :mod:`harness.falsify.report`)."""

    campaign: Campaign
    space: SearchSpace
    plant: str
    method: str
    seed: int
    budget: int
    batch: int | None
    criterion: str
    worst: bool
    history: list[Evaluation] = field(default_factory=list)
    first_failure: Evaluation | None = None
    counterexample: Evaluation | None = None  # the first failure, or with ``worst`` the worst sample
    closest: Evaluation | None = None  # the smallest margin seen (the counterexample when there is one)
    shrunk: Evaluation | None = None
    shrink_simulations: int = 0
    executor: dict = field(default_factory=dict)
    wall_s: float = math.nan

    @property
    def falsified(self) -> bool:
        """Whether the search found a failing sample."""
        return self.first_failure is not None

    @property
    def simulations(self) -> int:
        """Samples the search flew (the shrinking's not counted)."""
        return sum(1 for e in self.history if e.phase == "search")


def restrict(c: Campaign, controller: str | None) -> Campaign:
    """``c`` flying only ``controller`` (one of its controllers), or ``c`` itself for None."""
    if controller is None:
        return c
    if controller not in c.controllers:
        raise CampaignError(f"--controller {controller}: not flown by campaign {c.spec.name} (it flies "
                            f"{', '.join(c.controllers)})")
    spec = c.spec.model_copy(update={"controllers": [controller]})
    return Campaign(spec, c.base, c.source, c.scenario_path, c.text)


def check_criterion(c: Campaign, space: SearchSpace, criterion: str, plant: str) -> None:
    """Refuse ``--criterion NAME`` unless NAME is a criterion judged on the campaign's nominal sample."""
    if criterion == ALL:
        return
    from harness.run import criteria_for

    names = list(criteria_for(pinned(c, space.nominal()).scenario(0, plant)).criteria)
    if criterion not in names:
        raise CampaignError(f"--criterion {criterion}: not a criterion of campaign {c.spec.name}'s scenario; "
                            f"one of: all, {', '.join(names)}")


def check_space(c: Campaign, space: SearchSpace, plant: str) -> None:
    """Every variable at either end of its box (the others nominal) must make a valid scenario: refused before
    anything flies, with the campaign's message naming the path and value."""
    nominal = space.nominal()
    pinned(c, nominal).scenario(0, plant)
    for v in space.variables:
        for u in (0.0, 1.0) if v.kind == "box" else [(i + 0.5) / len(v.choices) for i in range(len(v.choices))]:
            try:
                pinned(c, {**nominal, v.path: v.value(u)}).scenario(0, plant)
            except CampaignError as exc:
                raise CampaignError(f"{c.source}: dispersions.{v.path}: the search box reaches a value that is not "
                                    f"a valid scenario: {str(exc).split(': ', 2)[-1]}") from None


def falsify(c: Campaign, plant: str, executor: Executor, *, method: str = "cmaes", budget: int = 100,
            seed: int = 0, criterion: str = ALL, worst: bool = False, batch: int | None = None,
            shrink_budget: int = DEFAULT_SHRINK_BUDGET,
            progress: Callable[[int, Evaluation | None], Any] | None = None) -> Search:
    """Search campaign ``c``'s space for a failing sample on ``plant``, flying through ``executor``.

    Parameters
    ----------
    method : ``cmaes``, ``tpe``, ``random`` or ``lhs`` (:mod:`harness.falsify.optimisers`).
    budget : simulations the search may fly (the shrinking has its own, ``shrink_budget``; 0: no shrinking).
    criterion : ``all``, or the one criterion whose margin is the objective.
    worst : go on to the whole budget for the worst sample instead of stopping at the first failure.
    batch : candidates per generation (default: the method's own, :mod:`harness.falsify.optimisers`).
    progress : called with the simulations just flown and the best evaluation so far.
    """
    t0 = time.perf_counter()
    space = search_space(c)
    s = Search(c, space, plant, method, seed, budget, batch, criterion, worst, executor=executor.describe())
    opt = make_optimiser(method, space, budget, seed, batch)

    def fly(points: Sequence[dict[str, Any]], phase: str) -> list[Evaluation]:
        first = len(s.history) + 1  # simulations are numbered from 1, as the exported scenarios name them
        cands = Candidates.of(c, points, first)
        rows = executor.fly(cands, range(first, first + len(points)))
        out = [Evaluation(k, phase, dict(p), robustness(rows[k], criterion))
               for k, p in zip(range(first, first + len(points)), points)]
        s.history += out
        return out

    while s.simulations < budget:
        us = opt.ask()
        whole = len(us) <= budget - s.simulations
        us = us[:budget - s.simulations]
        evals = fly([space.point(u) for u in us], "search")
        if whole:
            opt.tell(us, [e.margin for e in evals])
        for e in evals:
            if s.closest is None or e.margin < s.closest.margin:
                s.closest = e
            if e.robustness.falsified and s.first_failure is None:
                s.first_failure = e
        if progress is not None:
            progress(len(evals), s.closest)
        if s.first_failure is not None and not worst:
            break
    if worst:
        failing = [e for e in s.history if e.robustness.falsified]
        s.counterexample = min(failing, key=lambda e: e.margin) if failing else None
    else:
        s.counterexample = s.first_failure
    if s.counterexample is not None and shrink_budget > 0:
        def fly_shrink(points: Sequence[dict[str, Any]]) -> list[Robustness]:
            return [e.robustness for e in fly(points, "shrink")]

        values, r, used = shrink(space, s.counterexample.values, fly_shrink, shrink_budget, executor.parallel)
        s.shrink_simulations = used
        accepted = [e for e in s.history if e.phase == "shrink" and e.robustness is r] if r is not None else []
        s.shrunk = accepted[-1] if accepted else s.counterexample
    elif s.counterexample is not None:
        s.shrunk = s.counterexample
    s.wall_s = time.perf_counter() - t0
    return s
