# Model error (Sec. V.C.3) over its magnitude and onset: the controllers' model uses `factor`
# times the true Cm_alpha from `after_s` on, on the paper's -1.5 deg pitch step.
#   harness campaign campaigns/cm_alpha_estimate.yaml --out runs/cm_alpha_estimate [--plant jsbsim]
name: cm_alpha_estimate
description: "Cm_alpha estimate error: factor 0.3-1.7 of the true value, onset 0-10 s, on the paper's pitch step"
scenario: ../scenarios/cm_alpha_error.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 200
seed: 3
sampling: latin_hypercube
dispersions:
  failures.0.factor: {uniform: [0.3, 1.7]}
  failures.0.after_s: {uniform: [0, 10]}
  duration_s: {constant: 32}   # the base flies 20 s: an onset after 5 s would leave no final window (undetermined)
