"""``harness falsify CAMPAIGN --budget N``: search a campaign's dispersion space for a failing sample
(harness/falsify; docs/falsify.md).

Exit codes: 0 not falsified within the budget, 1 falsified (a counterexample was written), 2 bad input
(one line naming the cause and the field, before anything flies or is written).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.errors import UserError

__all__ = ["EXIT_FALSIFIED", "cmd_falsify", "register_cli"]

EXIT_FALSIFIED = 1
#: the most simulations one search may ask for (a mistyped budget would run for days)
MAX_BUDGET = 100_000


def _budget(text: str, flag: str, low: int) -> int:
    try:
        n = int(text)
    except ValueError:
        raise UserError(f"{flag} {text}: not a whole number") from None
    if not low <= n <= MAX_BUDGET:
        raise UserError(f"{flag} {n}: must be from {low} to {MAX_BUDGET}")
    return n


def cmd_falsify(args: argparse.Namespace) -> int:
    """Run the search, write the output directory, print what was found; returns the exit code."""
    from harness.campaign.runner import Executor, load_campaign
    from harness.falsify.optimisers import METHODS
    from harness.falsify.search import check_criterion, check_space, falsify, restrict
    from harness.falsify.space import search_space
    from harness.progress import progress_bar
    from harness.report.output import StagedOutput

    budget = _budget(args.budget, "--budget", 1)
    shrink_budget = _budget(args.shrink_budget, "--shrink-budget", 0)
    if args.method not in METHODS:
        raise UserError(f"--method {args.method}: not a method; choose one of {', '.join(METHODS)}")
    if args.seed < 0:
        raise UserError(f"--seed {args.seed}: must be 0 or more")
    if args.batch is not None and not 1 <= args.batch <= budget:
        raise UserError(f"--batch {args.batch}: must be from 1 to the budget ({budget})")
    if args.workers is not None and args.scheduler is None and args.workers < 0:
        raise UserError(f"--workers {args.workers}: must be 0 or more")
    c = restrict(load_campaign(args.campaign), args.controller)
    plant = args.plant or c.base.get("plant", "analytic")
    space = search_space(c)
    check_space(c, space, plant)
    check_criterion(c, space, args.criterion, plant)
    out = Path(args.out) if args.out else Path("runs") / f"{c.spec.name}_falsify"
    target = StagedOutput(out)  # checked (ours or new, writable) and locked before anything flies
    print(f"{c.spec.name}: searching {space.dim} parameters with {args.method} (seed {args.seed}, budget {budget}) "
          f"on the {plant} plant", flush=True)
    for v in space.variables:
        print(f"  {v.describe()}")
    with Executor(plant, args.workers, args.scheduler, warm=None) as ex:
        with progress_bar(budget, f"falsify {c.spec.name} ({args.method})") as bar:
            bar.unit = "sim"

            def progress(n, best) -> None:
                bar.update(n)
                if best is not None:
                    bar.set_postfix_str(f"smallest margin {best.margin:.3g}", refresh=False)

            s = falsify(c, plant, ex, method=args.method, budget=budget, seed=args.seed, criterion=args.criterion,
                        worst=args.worst, batch=args.batch, shrink_budget=shrink_budget, progress=progress)
        from harness.falsify.report import write_report

        write_report(target.path, s)
    target.commit()
    ff = s.first_failure
    if ff is not None:
        r, k = s.counterexample.robustness, s.counterexample
        print(f"falsified at simulation {ff.simulation} of {s.simulations} flown: {ff.robustness.reason}")
        print(f"counterexample (simulation {k.simulation}): margin {r.margin:.4g} ({r.controller}, {r.criterion}); "
              + ", ".join(f"{p} = {v:.6g}" if isinstance(v, float) else f"{p} = {v!r}"
                          for p, v in space.searched(k.values).items()))
        if s.shrunk is not None:
            moved = [v.path for v in space.variables if v.moved(s.shrunk.values[v.path]) > 0]
            print(f"shrunk ({s.shrink_simulations} more simulations): {len(moved)} of {space.dim} parameters moved "
                  f"from the nominal" + (": " + ", ".join(f"{p} = {s.shrunk.values[p]:.6g}" if isinstance(
                      s.shrunk.values[p], float) else f"{p} = {s.shrunk.values[p]!r}" for p in moved) if moved else ""))
        print(f"results: {out}/ (counterexample.yaml, counterexample_shrunk.yaml, falsify.json, report.html); "
              f"fly it with `harness run {out}/counterexample.yaml`")
        return EXIT_FALSIFIED
    best = s.closest
    print(f"not falsified in {s.simulations} simulations; smallest margin {best.margin:.4g} "
          f"({best.robustness.controller}, {best.robustness.criterion}) at simulation {best.simulation}")
    print(f"results: {out}/ (closest.yaml, falsify.json, report.html)")
    return 0


def register_cli(sub) -> None:
    """Add the ``falsify`` subcommand to the command line's subparsers."""
    from harness.falsify.optimisers import METHODS
    from harness.falsify.search import DEFAULT_SHRINK_BUDGET
    from harness.plants import names as plant_names

    p = sub.add_parser("falsify", help="search a campaign's dispersion space for a failing case (CMA-ES, TPE, "
                       "random, LHS) and shrink it")
    p.add_argument("campaign", help="campaign YAML file: its dispersions are the search space")
    p.add_argument("--budget", required=True, help="simulations the search may fly")
    p.add_argument("--method", default="cmaes", help=f"one of {', '.join(METHODS)} (default cmaes)")
    p.add_argument("--criterion", default="all", help="the criterion whose margin is searched (default all)")
    p.add_argument("--controller", help="fly only this one of the campaign's controllers")
    p.add_argument("--seed", type=int, default=0, help="the search's seed (default 0): the same seed, budget and "
                   "batch give the same search")
    p.add_argument("--worst", action="store_true", help="fly the whole budget for the worst sample instead of "
                   "stopping at the first failure")
    p.add_argument("--batch", type=int, help="candidates per generation (default: CMA-ES its population, TPE 1, "
                   "random and lhs 8)")
    p.add_argument("--shrink-budget", default=str(DEFAULT_SHRINK_BUDGET),
                   help=f"simulations the shrinking may fly (default {DEFAULT_SHRINK_BUDGET}; 0: none)")
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores; 0: this process)")
    p.add_argument("--scheduler", help="tcp://HOST:PORT of a dask.distributed scheduler, or 'local' (needs the [dask] "
                   "extra: pip install 'snac-ndi-harness[dask]')")
    p.add_argument("--plant", choices=plant_names(), help="override the base scenario's plant")
    p.add_argument("--out", help="output directory (default runs/<campaign>_falsify; replaced whole if it is one "
                   "the harness wrote)")
    p.set_defaults(func=cmd_falsify)


if __name__ == "__main__":
    sys.exit("run as `harness falsify`")
