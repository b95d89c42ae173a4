name: offdesign_200_8000
description: "NDI off the c172p model's design trim (issue 22): -1 deg pitch step at 1 s from trim at 200 ft/s, 8000 ft (a climb needs more than full throttle there), then -5 ft/s at 20 s; its steady pitch error comes from the model's error there"
aircraft: c172p
plant: jsbsim
trim: {airspeed_fps: 200, altitude_ft: 8000}
duration_s: 50
dt_s: 0.01
commands:
  - {channel: theta, time_s: 1.0, size: -1.0}
  - {channel: U, time_s: 20.0, size: -5.0}
controllers: [ndi, snac_ndi]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
