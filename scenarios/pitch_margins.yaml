name: pitch_margins
description: "Stability margins and handling qualities (issue 21): a 0.5 deg pitch step at the design point, NDI and SNAC-NDI at the paper's gains, with the handling-quality fit; flies on either plant (--plant jsbsim)"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 30
dt_s: 0.01
commands:
  - {channel: theta, time_s: 1.0, size: 0.5}
controllers: [ndi, snac_ndi]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
analysis: {margins: true, handling_qualities: true}
