name: velocity_doublet
description: "Ordinary flight, no failure: +-10 ft/s velocity doublet at the design point (+10 ft/s at 1 s, -10 ft/s at 16 s, back to trim at 31 s), 50 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 50
dt_s: 0.01
commands:
  - {channel: U, time_s: 1.0, size: 10.0}
  - {channel: U, time_s: 16.0, size: -20.0}
  - {channel: U, time_s: 31.0, size: 10.0}
controllers: [ndi, ndi+abc, snac_ndi, snac_ndi+abc, snac_ndi_sensed, snac_ndi_sensed+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
