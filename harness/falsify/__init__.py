"""``harness falsify``: search a campaign's dispersion space for a failing case (issue 24).

:mod:`~harness.falsify.space` turns the campaign's dispersions into a search box, :mod:`~harness.falsify.objective`
scores a flown sample by its smallest normalised margin, :mod:`~harness.falsify.optimisers` proposes candidates
(CMA-ES, TPE, random, Latin hypercube), :mod:`~harness.falsify.search` flies them through the campaign executors
and :mod:`~harness.falsify.shrink` moves a counterexample back towards the nominal; :mod:`~harness.falsify.report`
writes the results. docs/falsify.md describes it all.
"""
