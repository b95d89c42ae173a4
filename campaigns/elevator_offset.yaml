# Elevator offset (issue 23) over its size and onset: the surface sits `offset_deg` from where the
# servo puts it from `after_s` on, across a pitch step then a speed step of dispersed sizes.
#   harness campaign campaigns/elevator_offset.yaml --out runs/elevator_offset [--plant jsbsim]
name: elevator_offset
description: "Elevator offset: -2 to +2 deg, onset 1-12 s, across a pitch step (-2 to +2 deg at 4 s) and a speed step (-8 to +8 ft/s at 14 s)"
scenario: offset_base.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 200
seed: 23
sampling: latin_hypercube
dispersions:
  failures.0.offset_deg: {uniform: [-2, 2]}
  failures.0.after_s: {uniform: [1, 12]}
  commands.0.size: {uniform: [-2, 2]}          # pitch step, deg
  commands.1.size: {uniform: [-8, 8]}          # speed step, ft/s
