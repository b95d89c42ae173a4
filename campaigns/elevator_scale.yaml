# Elevator effectiveness failure (Sec. V.C.2) over its magnitude and onset, on the paper's
# -1.5 deg pitch step.
#   harness campaign campaigns/elevator_scale.yaml --out runs/elevator_scale [--plant jsbsim]
name: elevator_scale
description: "Elevator failure: effectiveness 0.2-0.9, onset 1.5-10 s, on the paper's pitch step"
scenario: ../scenarios/elevator_fail.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 200
seed: 2
sampling: latin_hypercube
dispersions:
  failures.0.factor: {uniform: [0.2, 0.9]}
  failures.0.after_s: {uniform: [1.5, 10]}
  duration_s: {constant: 32}   # the base flies 20 s: an onset after 5 s would leave no final window (undetermined)
