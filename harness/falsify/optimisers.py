"""The search methods behind one interface: each proposes a generation of candidates in unit coordinates
(:mod:`harness.falsify.space`) and is told their robustness, which it minimises.

- ``cmaes``: CMA-ES (the ``cma`` package) in the unit box, bounds handled by ``cma``'s own transformation; it
  starts at a point drawn from the seed with step 0.3 (a third of the box) and restarts, with a new start and
  twice the population (IPOP), when ``cma`` says it has converged. A categorical variable is searched as a
  continuous coordinate whose ``floor(u k)``-th cell is the value. A generation is one population
  (``4 + 3 ln d``, or ``--batch``).
- ``tpe``: optuna's Tree-structured Parzen Estimator (multivariate; its first 10 trials are random, optuna's
  default), with categorical variables as categorical. One trial at a time by default, as TPE is designed;
  ``--batch K`` asks K at a time (constant liar).
- ``random``: uniform in the box, the baseline.
- ``lhs``: a Latin hypercube of the whole budget (scipy.stats.qmc), flown in order, the stratified baseline.
- ``montecarlo`` (benchmarks): the campaign's own distributions, what ``harness campaign`` samples.

Every method draws its randomness from the seed alone, so a search is repeated exactly by its seed, batch and
budget, whatever flies the samples (the executor, the number of workers).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from harness.falsify.space import SearchSpace

__all__ = ["METHODS", "Optimiser", "make_optimiser"]

#: the methods ``--method`` offers
METHODS = ("cmaes", "tpe", "random", "lhs")
#: the batch of the sampling baselines: any number gives the same candidates in the same order
SAMPLING_BATCH = 8


class Optimiser:
    """Proposes candidates (:meth:`ask`: unit coordinates, one generation), learns their robustness (:meth:`tell`)."""

    name = ""

    def __init__(self, space: SearchSpace, budget: int, seed: int, batch: int | None = None) -> None:
        self.space, self.budget, self.seed = space, budget, seed
        self.rng = np.random.default_rng([seed, 24])
        self.batch = batch

    def ask(self) -> list[np.ndarray]:
        """The next candidates, as unit-box coordinates (one array of :attr:`SearchSpace.dim` each)."""
        raise NotImplementedError

    def tell(self, us: Sequence[np.ndarray], margins: Sequence[float]) -> None:
        """The robustness of the candidates of the last :meth:`ask`, in its order."""


class RandomSearch(Optimiser):
    name = "random"

    def ask(self) -> list[np.ndarray]:
        return list(self.rng.random((self.batch or SAMPLING_BATCH, self.space.dim)))


class LatinHypercube(Optimiser):
    name = "lhs"

    def __init__(self, space, budget, seed, batch=None) -> None:
        super().__init__(space, budget, seed, batch)
        from scipy.stats import qmc

        self.design = qmc.LatinHypercube(d=space.dim, seed=self.rng).random(budget)
        self.next = 0

    def ask(self) -> list[np.ndarray]:
        n = self.batch or SAMPLING_BATCH
        if self.next >= len(self.design):  # past the budget (a caller flying more): a fresh hypercube
            from scipy.stats import qmc

            self.design, self.next = qmc.LatinHypercube(d=self.space.dim, seed=self.rng).random(self.budget), 0
        out = list(self.design[self.next:self.next + n])
        self.next += len(out)
        return out


class MonteCarlo(Optimiser):
    """The campaign's own dispersions (normal draws are denser at the mean), mapped into the box."""

    name = "montecarlo"

    def ask(self) -> list[np.ndarray]:
        n = self.batch or SAMPLING_BATCH
        q = self.rng.random((n, self.space.dim))
        cols = []
        for j, v in enumerate(self.space.variables):
            d = self.space.campaign.spec.dispersions.get(v.path)
            vals = d.ppf(q[:, j]) if d is not None else [v.value(x) for x in q[:, j]]  # a grid path: uniform
            cols.append([v.unit(x) for x in vals])
        return [np.clip(np.array(row), 0.0, 1.0) for row in zip(*cols)]


class CMAES(Optimiser):
    name = "cmaes"
    SIGMA0 = 0.3
    #: when a run has converged (then it restarts): steps under 0.1% of the box, margins flat to 1e-4 over a
    #: few generations, or no progress for 15 generations (a simulation budget is a few hundred, not cma's
    #: defaults' thousands)
    TOLERANCES = {"tolx": 1e-3, "tolfun": 1e-4, "tolfunhist": 1e-4, "tolflatfitness": 3, "tolstagnation": 15}

    def __init__(self, space, budget, seed, batch=None) -> None:
        super().__init__(space, budget, seed, batch)
        self.popsize = batch or (4 + int(3 * math.log(max(space.dim, 1))))
        self.restarts = 0
        self._start()

    def _start(self) -> None:
        import cma

        x0 = self.rng.random(self.space.dim)
        opts = {"bounds": [0.0, 1.0], "seed": int(self.rng.integers(1, 2**31 - 1)), "popsize": self.popsize,
                "verbose": -9, **self.TOLERANCES}
        if self.space.dim == 1:  # cma's step-size adaptation needs two coordinates; the second is left unused
            x0 = np.append(x0, 0.5)
        self.es = cma.CMAEvolutionStrategy(list(x0), self.SIGMA0, opts)
        self.pending: list[np.ndarray] = []

    def ask(self) -> list[np.ndarray]:
        if self.es.stop():
            self.restarts += 1
            self.popsize *= 2
            self._start()
        self.pending = [np.asarray(x, dtype=float) for x in self.es.ask()]
        return [np.clip(x[:self.space.dim], 0.0, 1.0) for x in self.pending]

    def tell(self, us, margins) -> None:
        self.es.tell(self.pending, [float(m) for m in margins])


class TPE(Optimiser):
    name = "tpe"

    def __init__(self, space, budget, seed, batch=None) -> None:
        super().__init__(space, budget, seed, batch)
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        sampler = optuna.samplers.TPESampler(seed=int(self.rng.integers(0, 2**31 - 1)), multivariate=True,
                                             constant_liar=(batch or 1) > 1)
        self.study = optuna.create_study(direction="minimize", sampler=sampler)
        self.trials: list = []

    def ask(self) -> list[np.ndarray]:
        import optuna

        dist = optuna.distributions
        distributions: dict[str, dist.BaseDistribution] = {
            f"x{j}": (dist.FloatDistribution(0.0, 1.0) if v.kind == "box"
                      else dist.CategoricalDistribution(list(range(len(v.choices)))))
            for j, v in enumerate(self.space.variables)}
        self.trials = [self.study.ask(distributions) for _ in range(self.batch or 1)]
        out = []
        for t in self.trials:
            u = [t.params[f"x{j}"] if v.kind == "box" else (t.params[f"x{j}"] + 0.5) / len(v.choices)
                 for j, v in enumerate(self.space.variables)]
            out.append(np.array(u, dtype=float))
        return out

    def tell(self, us, margins) -> None:
        for t, m in zip(self.trials, margins):
            self.study.tell(t, float(m))


_CLASSES = {c.name: c for c in (CMAES, TPE, RandomSearch, LatinHypercube, MonteCarlo)}


def make_optimiser(method: str, space: SearchSpace, budget: int, seed: int, batch: int | None = None) -> Optimiser:
    """The optimiser ``method`` (:data:`METHODS`, or ``montecarlo``) over ``space``."""
    if method not in _CLASSES:
        from harness.errors import UserError

        raise UserError(f"--method {method}: not a method; choose one of {', '.join(METHODS)}")
    return _CLASSES[method](space, budget, seed, batch)
