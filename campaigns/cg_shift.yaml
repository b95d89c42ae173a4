# An aft c.g. shift (issue 23): the plant's Cm_alpha at `factor` of its value from `after_s` on,
# with an elevator offset, across a pitch step then a speed step of dispersed sizes. The
# controllers' model keeps the healthy Cm_alpha.
#   harness campaign campaigns/cg_shift.yaml --out runs/cg_shift [--plant jsbsim]
name: cg_shift
description: "c.g.-like shift: true Cm_alpha 0.4-1.0 of its value from 0-10 s, with an elevator offset of -2 to +2 deg from 1-12 s, across a pitch step (-2 to +2 deg at 4 s) and a speed step (-8 to +8 ft/s at 14 s)"
scenario: offset_base.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 200
seed: 24
sampling: latin_hypercube
dispersions:
  failures.1.factor: {uniform: [0.4, 1.0]}
  failures.1.after_s: {uniform: [0, 10]}
  failures.0.offset_deg: {uniform: [-2, 2]}
  failures.0.after_s: {uniform: [1, 12]}
  commands.0.size: {uniform: [-2, 2]}          # pitch step, deg
  commands.1.size: {uniform: [-8, 8]}          # speed step, ft/s
