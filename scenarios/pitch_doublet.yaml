name: pitch_doublet
description: "Ordinary flight, no failure: +-3 deg pitch doublet at the design point (+3 deg at 1 s, -3 deg at 11 s, back to trim at 21 s), 50 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 50
dt_s: 0.01
commands:
  - {channel: theta, time_s: 1.0, size: 3.0}
  - {channel: theta, time_s: 11.0, size: -6.0}
  - {channel: theta, time_s: 21.0, size: 3.0}
controllers: [ndi, ndi+abc, snac_ndi, snac_ndi+abc, snac_ndi_sensed, snac_ndi_sensed+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
