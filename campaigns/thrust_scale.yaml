# Engine failure (Sec. V.C.1) over its magnitude and onset: the engine gives `factor` of its
# thrust from `after_s` on, during the +16.8 ft/s velocity step of the paper's case.
#   harness campaign campaigns/thrust_scale.yaml --out runs/thrust_scale [--plant jsbsim]
name: thrust_scale
description: "Thrust failure: remaining thrust fraction 0.4-0.9, onset 2-15 s, on the paper's velocity step"
scenario: ../scenarios/engine_fail.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 200
seed: 1
sampling: latin_hypercube
dispersions:
  failures.0.factor: {uniform: [0.4, 0.9]}
  failures.0.after_s: {uniform: [2, 15]}
