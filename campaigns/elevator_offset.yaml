# Elevator offset (issue 23) over its size and onset: the surface sits `offset_deg` from where the
# servo puts it from `after_s` on, then a pitch step and a speed step of dispersed sizes and times.
# The onset comes before the steps: an offset appearing during a step's response is a disturbance the
# 4 deg/s rate limiter lets through (1.2 deg of theta for 1.7 deg of offset, with every corrector, the
# paper's included), which the step's overshoot criterion would charge to the step (docs/campaigns.md).
#   harness campaign campaigns/elevator_offset.yaml --out runs/elevator_offset [--plant jsbsim]
name: elevator_offset
description: "Elevator offset: -2 to +2 deg from 0.5-3.5 s, then a pitch step (-2 to +2 deg at 4-8 s) and a speed step (-8 to +8 ft/s at 10-16 s)"
scenario: offset_base.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 200
seed: 23
sampling: latin_hypercube
dispersions:
  failures.0.offset_deg: {uniform: [-2, 2]}
  failures.0.after_s: {uniform: [0.5, 3.5]}
  commands.0.size: {uniform: [-2, 2]}          # pitch step, deg
  commands.0.time_s: {uniform: [4, 8]}
  commands.1.size: {uniform: [-8, 8]}          # speed step, ft/s
  commands.1.time_s: {uniform: [10, 16]}
