name: offset_regulation
description: "Ordinary flight, no failure, off the design trim: trimmed at 150 ft/s and 3000 ft, regulation from a small offset (U +5 ft/s, theta +1 deg, Q +0.5 deg/s), 40 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 150.0, altitude_ft: 3000}
duration_s: 40
dt_s: 0.01
initial_offset: {U_fps: 5.0, theta_deg: 1.0, Q_dps: 0.5}
controllers: [ndi, ndi+abc, snac_ndi, snac_ndi+abc, snac_ndi_sensed, snac_ndi_sensed+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
