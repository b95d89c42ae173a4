name: offset_base
description: "issue 23's offset case, the base of campaigns/elevator_offset.yaml and campaigns/cg_shift.yaml: the elevator sits 1.5 deg trailing edge up from 2 s; +2 deg pitch step at 4 s, -8 ft/s speed step at 14 s; 40 s, calm air, exact sensors"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 40                 # the last command at most at 16 s (the campaigns): a final window of 10 s from 30 s
dt_s: 0.01
commands:                      # the campaigns disperse their sizes and times
  - {channel: theta, time_s: 4.0, size: 2.0}
  - {channel: U, time_s: 14.0, size: -8.0}
controllers: [ndi+abc, snac_ndi+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
adaptation: {learning_rate_velocity: 0.01, learning_rate_pitch: 0.13, sigma: 1.0e-4}
failures:
  - {kind: elevator_offset, offset_deg: -1.5, after_s: 2.0}
  - {kind: cm_alpha_true, factor: 1.0, after_s: 0.0}   # healthy here; campaigns/cg_shift.yaml disperses it
