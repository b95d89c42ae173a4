"""Spread of retrained SNAC critics against the shipped one (docs/snac.md, "Determinism").

    python3 benchmarks/snac_spread.py 0 1 2     # seeds to retrain; about 1-5 min each

Prints, per seed: weight distance (relative norm per layer), costate deviation on a 5^4 grid of
|X|_inf <= 1 (max |dlambda_i| / max |lambda_i|), and the relative change of Jperf of every SNAC
controller in the four Table 3 scenarios. Seed 0 is the shipped settings: on the machine that
trained the shipped critic it gives zeros; elsewhere, the machine-to-machine spread.
"""
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

import controllers.snac_training as st
from aircraft_models.aircraft import load_aircraft
from controllers import snac
from harness.run import run_scenario
from harness.scenario import load_scenario

SCENARIOS = Path(__file__).parents[1] / "scenarios"


def costs(critic, c182) -> dict:
    """Jperf of every controller of Table 3 rows 1-4, flying ``critic``."""
    snac._CRITICS[(c182.content_hash(), snac.SNACSettings().content_hash())] = critic
    orig = snac.load_critic
    snac.load_critic = lambda *a, **k: critic  # SNAC-NDI loads its critic directly
    try:
        return {row: {r.controller: r.info.get("jperf")
                      for r in run_scenario(load_scenario(SCENARIOS / f"table3_row{row}.yaml")).runs}
                for row in (1, 2, 3, 4)}
    finally:
        snac.load_critic = orig
        snac._CRITICS.clear()


def main(seeds: list[int]) -> None:
    c182 = load_aircraft("cessna182")
    shipped = snac.load_critic(c182)
    grid = np.array(list(itertools.product(np.linspace(-1, 1, 5), repeat=4)))
    ref = shipped.costate_batch(grid)
    base = costs(shipped, c182)
    print("shipped", json.dumps(base), flush=True)
    w_ref = dict(np.load(snac.SHIPPED_DIR / f"{snac.artifact_key(c182, snac.SNACSettings())}.npz"))
    for seed in seeds:
        t = time.time()
        settings = snac.SNACSettings(seed=seed)
        tr = st.train_critic(c182, settings)
        c = snac.Critic(tr.weights, settings, dict(tr.metadata))
        lam = c.costate_batch(grid)
        cs = costs(c, c182)
        print(json.dumps({
            "seed": seed, "train_s": round(time.time() - t, 1),
            "weight_rel_norm": {k: float(np.linalg.norm(tr.weights[k] - w_ref[k]) / np.linalg.norm(w_ref[k]))
                                for k in sorted(w_ref) if k.startswith("W")},
            "costate_dev": (np.abs(lam - ref).max(axis=0) / np.abs(ref).max(axis=0)).tolist(),
            "jperf_rel": {row: {k: cs[row][k] / base[row][k] - 1 for k in cs[row] if k != "ndi"} for row in cs},
        }), flush=True)


if __name__ == "__main__":
    main([int(s) for s in sys.argv[1:]] or [0])
