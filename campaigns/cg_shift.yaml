# An aft c.g. shift (issue 23): the plant's Cm_alpha at `factor` of its value from the start (a
# loading condition; the aircraft starts from the healthy trim), with an elevator offset from 0.5-3.5 s,
# then a pitch step and a speed step of dispersed sizes and times (as campaigns/elevator_offset.yaml).
# The controllers' model keeps the healthy Cm_alpha.
#   harness campaign campaigns/cg_shift.yaml --out runs/cg_shift [--plant jsbsim]
name: cg_shift
description: "c.g.-like shift: true Cm_alpha 0.4-1.0 of its value from 0 s, with an elevator offset of -2 to +2 deg from 0.5-3.5 s, then a pitch step (-2 to +2 deg at 4-8 s) and a speed step (-8 to +8 ft/s at 10-16 s)"
scenario: offset_base.yaml
controllers: [ndi+abc, snac_ndi+abc]
samples: 200
seed: 24
sampling: latin_hypercube
dispersions:
  failures.1.factor: {uniform: [0.4, 1.0]}
  failures.0.offset_deg: {uniform: [-2, 2]}
  failures.0.after_s: {uniform: [0.5, 3.5]}
  commands.0.size: {uniform: [-2, 2]}          # pitch step, deg
  commands.0.time_s: {uniform: [4, 8]}
  commands.1.size: {uniform: [-8, 8]}          # speed step, ft/s
  commands.1.time_s: {uniform: [10, 16]}
