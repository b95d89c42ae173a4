# A dozen samples of campaigns/elevator_scale.yaml (magnitude and onset), for the nightly regression.
name: elevator_scale_small
scenario: ../../scenarios/elevator_fail.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 12
seed: 5
sampling: latin_hypercube
dispersions:
  failures.0.factor: {uniform: [0.2, 0.9]}
  failures.0.after_s: {uniform: [1.5, 10]}
  duration_s: {constant: 32}   # the base flies 20 s: an onset after 5 s would leave no final window (undetermined)
