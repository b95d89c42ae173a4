# A dozen samples of campaigns/cm_alpha_estimate.yaml (magnitude and onset), for the nightly regression.
name: cm_alpha_estimate_small
scenario: ../../scenarios/cm_alpha_error.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 12
seed: 5
sampling: latin_hypercube
dispersions:
  failures.0.factor: {uniform: [0.3, 1.7]}
  failures.0.after_s: {uniform: [0, 10]}
  duration_s: {constant: 32}   # the base flies 20 s: an onset after 5 s would leave no final window (undetermined)
