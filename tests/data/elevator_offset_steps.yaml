name: elevator_offset_steps
description: "issue 23's offset case: the elevator sits 1.5 deg trailing edge up from 2 s; +2 deg pitch step at 4 s, -8 ft/s speed step at 14 s, 40 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 40
dt_s: 0.01
commands:
  - {channel: theta, time_s: 4.0, size: 2.0}
  - {channel: U, time_s: 14.0, size: -8.0}
controllers: [ndi, ndi+abc, ndi+abc_desired, snac_ndi, snac_ndi+abc, snac_ndi+abc_desired]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
adaptation: {learning_rate_velocity: 0.01, learning_rate_pitch: 0.13, sigma: 1.0e-4}
failures:
  - {kind: elevator_offset, offset_deg: -1.5, after_s: 2.0}
