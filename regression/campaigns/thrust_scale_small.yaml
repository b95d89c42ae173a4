# A dozen samples of campaigns/thrust_scale.yaml (magnitude and onset), for the nightly regression.
name: thrust_scale_small
scenario: ../../scenarios/engine_fail.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 12
seed: 5
sampling: latin_hypercube
dispersions:
  failures.0.factor: {uniform: [0.4, 0.9]}
  failures.0.after_s: {uniform: [2, 15]}
