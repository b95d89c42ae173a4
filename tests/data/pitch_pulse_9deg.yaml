name: pitch_pulse_9deg
description: "a transient 9 deg pitch command (no steady state at the trim airspeed)"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 30
dt_s: 0.01
commands:
  - {channel: theta, time_s: 2.0, size: 9.0}
  - {channel: theta, time_s: 6.0, size: -9.0}
controllers: [ndi, ndi+abc, snac_ndi, snac_ndi+abc, snac_ndi_sensed+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
