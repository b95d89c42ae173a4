# A planted rare failing region for benchmarks/bench_falsify.py (issue 24): NDI with the bias corrector
# fails the engine-failure case only when the remaining thrust is within 0.01 of the box's lower edge (0.59-0.60)
# and the loss starts within the first 2-4 s, inside the +16.8 ft/s velocity step (the speed loop, already at
# full throttle for the step, cannot settle within 15 s): about 0.7% of the box (0.68% by the benchmark's
# 10000-sample Latin hypercube, 95% CI 0.54-0.86%).
name: planted_thrust
description: "Planted rare failure: thrust fraction 0.59-1.0, onset 0-15 s, on the paper's velocity step; ndi+abc fails only for a thrust fraction under about 0.60 lost within the first seconds"
scenario: ../../scenarios/engine_fail.yaml
controllers: [ndi+abc]
samples: 100
seed: 24
dispersions:
  failures.0.factor: {uniform: [0.59, 1.0]}
  failures.0.after_s: {uniform: [0, 15]}
