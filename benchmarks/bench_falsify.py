"""Falsification benchmark in the ARCH-COMP falsification format (issue 24): for each target, per method, the
falsification rate over the seeds (FR, successful trials / trials), the mean and median number of simulations
to the first failure over the successful trials, within a budget of simulations per trial; Monte Carlo (the
campaign's own dispersions, what `harness campaign` samples) beside the methods. As the ARCH figures leave out
the trials that ran out of budget, two figures that count them are beside: the Kaplan-Meier median (a miss is a
trial censored at the budget: "> budget" when fewer than half the trials falsified) and the mean with a miss
counted as the budget (a lower bound of the true mean).

Targets: the shipped failure campaigns (`campaigns/thrust_scale.yaml`, `elevator_scale.yaml`,
`cm_alpha_estimate.yaml`) with each of their controllers alone, and two planted rare regions: NDI with the bias
corrector fails only when the thrust loss is deep and early (`benchmarks/falsify/planted_thrust.yaml`, thrust
fraction 0.59-1.0, budget 300; `planted_thrust_narrow.yaml`, the same failure in the box 0.60-1.0, budget 2000).
A planted region's failing share p of its box is measured by a Latin hypercube of ``--volume`` samples, with its
95% Wilson interval; 1/p is what uniform random sampling needs, the expected number of simulations to its first
failure (geometric: median ln 2/p), and the issue's target is checked against it: 20 of 20 seeds, a median of at
most (1/p)/10 (also against the interval's low end of 1/p) and under 60. Analytic plant, flown in this process
(the search does not depend on the executor). It takes minutes: it is a benchmark, not a test.

    python benchmarks/bench_falsify.py [--seeds 20] [--budget N (default: each target's own)]
        [--targets planted,planted_narrow,thrust_scale,...] [--methods cmaes,tpe,random,lhs,montecarlo]
        [--volume 10000]
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.campaign.report import wilson  # noqa: E402
from harness.campaign.runner import Executor, load_campaign  # noqa: E402
from harness.falsify.search import falsify, restrict  # noqa: E402

#: target name -> (campaign file, controller or None for the campaign's own, budget per trial). The narrow
#: region's budget is 2-4/p (p is 0.05-0.2%): uniform sampling misses it within the budget in at most exp(-2),
#: about 14% of the trials, and the Kaplan-Meier median counts those as censored
TARGETS = {
    "planted": (ROOT / "benchmarks" / "falsify" / "planted_thrust.yaml", None, 300),
    "planted_narrow": (ROOT / "benchmarks" / "falsify" / "planted_thrust_narrow.yaml", None, 2000),
    **{f"{name}/{ctrl}": (ROOT / "campaigns" / f"{name}.yaml", ctrl, 300)
       for name in ("thrust_scale", "elevator_scale", "cm_alpha_estimate") for ctrl in ("ndi+abc", "snac_ndi+abc")},
}
PLANTED = ("planted", "planted_narrow")
METHODS = ("cmaes", "tpe", "random", "lhs", "montecarlo")
#: the issue's target on a planted region: every seed falsifies, the median is at most this share of what
#: uniform sampling needs (1/p) and under TARGET_MEDIAN simulations
TARGET_SHARE, TARGET_MEDIAN = 0.1, 60


def km_median(sims: list[int], trials: int) -> float:
    """Kaplan-Meier median of the simulations to the first failure over ``trials`` trials, those not in ``sims``
    censored at the budget (after every observed failure): the smallest count at which the estimated share of
    trials still unfalsified is at most a half; inf when that share never falls to a half within the budget."""
    alive, surviving = trials, 1.0
    for t in sorted(set(sims)):
        d = sims.count(t)
        surviving *= 1 - d / alive
        alive -= d
        if surviving <= 0.5:
            return float(t)
    return math.inf


def same_draws_as_random(c, seed: int = 0) -> bool:
    """Whether Monte Carlo's draws are random search's (every dispersion uniform: the same stream, the same box)."""
    from harness.falsify.optimisers import make_optimiser
    from harness.falsify.space import search_space

    space = search_space(c)
    a, b = (make_optimiser(m, space, 8, seed).ask() for m in ("random", "montecarlo"))
    return all(np.allclose(x, y, rtol=0, atol=1e-12) for x, y in zip(a, b))


def failing_volume(ex: Executor, path: Path, n: int) -> tuple[int, int]:
    """(failing, flown) of a Latin hypercube of ``n`` samples of the campaign's box (the region's share)."""
    c = load_campaign(path)
    s = falsify(c, "analytic", ex, method="lhs", budget=n, seed=12345, worst=True, shrink_budget=0)
    return sum(e.robustness.falsified for e in s.history), s.simulations


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--budget", type=int, default=None, help="simulations per trial (default: each target's own: "
                    + ", ".join(f"{t} {b}" for t, (_, _, b) in TARGETS.items() if t in PLANTED) + ", others 300)")
    ap.add_argument("--targets", default=",".join(TARGETS), help=f"comma-separated, from {', '.join(TARGETS)} "
                    "(a prefix selects all its controllers: thrust_scale)")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--volume", type=int, default=10000, help="LHS samples measuring a planted region (0: none)")
    args = ap.parse_args()
    wanted = [t for t in TARGETS if any(t == w or t.startswith(w + "/") for w in args.targets.split(","))]
    methods = args.methods.split(",")
    budgets = {t: args.budget or TARGETS[t][2] for t in wanted}
    print(f"falsification benchmark: {args.seeds} seeds, budget per trial "
          + ", ".join(f"{t} {b}" for t, b in budgets.items() if t in PLANTED)
          + (f", others {args.budget or 300}" if any(t not in PLANTED for t in wanted) else "")
          + " simulations, analytic plant")
    need: dict[str, tuple[float, float, float]] = {}  # planted target -> 1/p, and its 95% interval (low, high)
    with Executor("analytic", workers=0) as ex:
        for target in (t for t in wanted if t in PLANTED and args.volume):
            t0 = time.perf_counter()
            k, n = failing_volume(ex, TARGETS[target][0], args.volume)
            lo, hi = wilson(k, n)
            p = k / n
            need[target] = (1 / p if k else math.inf, 1 / hi, 1 / lo if lo > 0 else math.inf)
            print(f"{target}: {k} of {n} LHS samples fail: p = {p:.3%} of the box (95% Wilson CI {lo:.3%} to "
                  f"{hi:.3%}); a uniform sampler needs 1/p = {need[target][0]:.0f} simulations to its first failure "
                  f"on average (CI {need[target][1]:.0f} to {need[target][2]:.0f}), median ln 2/p = "
                  f"{math.log(2) / p if k else math.inf:.0f} ({time.perf_counter() - t0:.0f} s)", flush=True)
        print()
        print("| target | method | FR | mean sims | median sims | median (KM) | mean (miss = budget) | min-max sims "
              "| smallest margin (median) | wall s |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        verdicts = []
        for target in wanted:
            path, ctrl, _ = TARGETS[target]
            budget = budgets[target]
            c = restrict(load_campaign(path), ctrl)
            rows: dict[str, str] = {}
            for method in methods:
                t0 = time.perf_counter()
                if method == "montecarlo" and "random" in rows and same_draws_as_random(c):
                    print(rows["random"].replace("| random |", "| montecarlo |", 1)
                          .rsplit("|", 2)[0] + "| = random |", flush=True)
                    continue
                sims, margins = [], []
                for seed in range(args.seeds):
                    s = falsify(c, "analytic", ex, method=method, budget=budget, seed=seed, shrink_budget=0)
                    margins.append(s.closest.margin)
                    if s.first_failure is not None:
                        sims.append(s.first_failure.simulation)
                fr = f"{len(sims)}/{args.seeds}"
                mean = f"{statistics.mean(sims):.1f}" if sims else "-"
                med = f"{statistics.median(sims):.1f}" if sims else "-"
                km = km_median(sims, args.seeds)
                kms = f"{km:.0f}" if math.isfinite(km) else f"> {budget}"
                capped = statistics.mean(sims + [budget] * (args.seeds - len(sims)))
                capm = f"{capped:.1f}" if len(sims) == args.seeds else f">= {capped:.1f}"
                span = f"{min(sims)}-{max(sims)}" if sims else "-"
                rows[method] = (f"| {target} | {method} | {fr} | {mean} | {med} | {kms} | {capm} | {span} | "
                                f"{statistics.median(margins):.3g} | {time.perf_counter() - t0:.0f} |")
                print(rows[method], flush=True)
                if target in need and method in ("cmaes", "tpe"):
                    inv, inv_lo, _ = need[target]
                    median = statistics.median(sims) if len(sims) == args.seeds else math.inf
                    met = median <= TARGET_SHARE * inv and median < TARGET_MEDIAN
                    verdicts.append(f"{target}, {method}: {fr} falsified, median {median:.1f} against (1/p)/10 = "
                                    f"{TARGET_SHARE * inv:.1f} (the CI's low end: {TARGET_SHARE * inv_lo:.1f}) and "
                                    f"{TARGET_MEDIAN}: {'met' if met else 'not met'}"
                                    + ("" if not met or median <= TARGET_SHARE * inv_lo else
                                       " (not at the CI's low end)"))
        if verdicts:
            print()
            print(f"issue 24's target (20 of 20 seeds, median <= (1/p)/10 and < {TARGET_MEDIAN}):")
            for v in verdicts:
                print(f"  {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
