"""Falsification benchmark in the ARCH-COMP falsification format (issue 24): for each target, per method, the
falsification rate over the seeds (FR, successful trials / trials), the mean and median number of simulations
to the first failure over the successful trials, within a budget of simulations per trial; Monte Carlo (the
campaign's own dispersions, what `harness campaign` samples) beside the methods.

Targets: the shipped failure campaigns (`campaigns/thrust_scale.yaml`, `elevator_scale.yaml`,
`cm_alpha_estimate.yaml`) with each of their controllers alone, and the planted rare region
(`benchmarks/falsify/planted_thrust.yaml`: NDI with the bias corrector fails only when the thrust fraction is
under about 0.60 and the loss starts within the first seconds), whose failing share of the box is measured
here by a Latin hypercube of ``--volume`` samples (with its 95% Wilson interval). Analytic plant, flown in this
process (the search does not depend on the executor). It takes minutes: it is a benchmark, not a test.

    python benchmarks/bench_falsify.py [--seeds 20] [--budget 300] [--targets planted,thrust_scale,...]
                                       [--methods cmaes,tpe,random,lhs,montecarlo] [--volume 1000]
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.campaign.report import wilson  # noqa: E402
from harness.campaign.runner import Executor, load_campaign  # noqa: E402
from harness.falsify.search import falsify, restrict  # noqa: E402

#: target name -> (campaign file, controller or None for the campaign's own)
TARGETS = {
    "planted": (ROOT / "benchmarks" / "falsify" / "planted_thrust.yaml", None),
    **{f"{name}/{ctrl}": (ROOT / "campaigns" / f"{name}.yaml", ctrl)
       for name in ("thrust_scale", "elevator_scale", "cm_alpha_estimate") for ctrl in ("ndi+abc", "snac_ndi+abc")},
}
METHODS = ("cmaes", "tpe", "random", "lhs", "montecarlo")


def failing_volume(ex: Executor, path: Path, n: int) -> tuple[int, int]:
    """(failing, flown) of a Latin hypercube of ``n`` samples of the campaign's box (the region's share)."""
    c = load_campaign(path)
    s = falsify(c, "analytic", ex, method="lhs", budget=n, seed=12345, worst=True, shrink_budget=0)
    return sum(e.robustness.falsified for e in s.history), s.simulations


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--budget", type=int, default=300)
    ap.add_argument("--targets", default=",".join(TARGETS), help=f"comma-separated, from {', '.join(TARGETS)} "
                    "(a prefix selects all its controllers: thrust_scale)")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--volume", type=int, default=1000, help="LHS samples measuring the planted region (0: none)")
    args = ap.parse_args()
    wanted = [t for t in TARGETS if any(t == w or t.startswith(w + "/") for w in args.targets.split(","))]
    methods = args.methods.split(",")
    print(f"falsification benchmark: {args.seeds} seeds, budget {args.budget} simulations per trial, analytic plant")
    with Executor("analytic", workers=0) as ex:
        if "planted" in wanted and args.volume:
            t0 = time.perf_counter()
            k, n = failing_volume(ex, TARGETS["planted"][0], args.volume)
            lo, hi = wilson(k, n)
            print(f"planted region: {k} of {n} LHS samples fail: {k / n:.2%} of the box (95% CI {lo:.2%} to "
                  f"{hi:.2%}); random sampling needs 1/p = {n / max(k, 1):.0f} simulations on average, median "
                  f"ln 2/p = {math.log(2) * n / max(k, 1):.0f} ({time.perf_counter() - t0:.0f} s)", flush=True)
        print()
        print("| target | method | FR | mean sims | median sims | min-max sims | smallest margin (median) | wall s |")
        print("|---|---|---|---|---|---|---|---|")
        for target in wanted:
            path, ctrl = TARGETS[target]
            c = restrict(load_campaign(path), ctrl)
            for method in methods:
                t0 = time.perf_counter()
                sims, margins = [], []
                for seed in range(args.seeds):
                    s = falsify(c, "analytic", ex, method=method, budget=args.budget, seed=seed, shrink_budget=0)
                    margins.append(s.closest.margin)
                    if s.first_failure is not None:
                        sims.append(s.first_failure.simulation)
                fr = f"{len(sims)}/{args.seeds}"
                mean = f"{statistics.mean(sims):.1f}" if sims else "-"
                med = f"{statistics.median(sims):.1f}" if sims else "-"
                span = f"{min(sims)}-{max(sims)}" if sims else "-"
                print(f"| {target} | {method} | {fr} | {mean} | {med} | {span} | {statistics.median(margins):.3g} | "
                      f"{time.perf_counter() - t0:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
