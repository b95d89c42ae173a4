# The narrower planted rare region for benchmarks/bench_falsify.py (issue 24): planted_thrust.yaml's failure
# (NDI with the bias corrector, the paper's +16.8 ft/s velocity step, a thrust loss) with the thrust box starting
# at 0.60 instead of 0.59. ndi+abc fails only when the loss is both deep (a remaining thrust fraction of
# 0.600-0.607) and early (an onset from 0 to at most 2.2 s, the shallower the loss the earlier): a triangle of
# 0.1-0.2% of the box (0.09% by the benchmark's 10000-sample Latin hypercube, 95% CI 0.05-0.17%; 0.18% by a
# 0.0005 x 0.1 s grid of the corner), so uniform sampling needs 500-1100 simulations.
name: planted_thrust_narrow
description: "Planted rare failure, narrow: thrust fraction 0.60-1.0, onset 0-15 s, on the paper's velocity step; ndi+abc fails only for a thrust fraction under about 0.607 lost within the first 2 s"
scenario: ../../scenarios/engine_fail.yaml
controllers: [ndi+abc]
samples: 100
seed: 24
dispersions:
  failures.0.factor: {uniform: [0.60, 1.0]}
  failures.0.after_s: {uniform: [0, 15]}
