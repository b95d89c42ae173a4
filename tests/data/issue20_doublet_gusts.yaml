name: issue20_doublet_gusts
description: "Issue 20, case 1: a 3 deg pitch doublet (up at 2 s, down at 8 s, back at 14 s), a 15 ft/s vertical 1-cosine gust over 3 s at 9 s and a 6 ft/s horizontal one over 2 s at 20 s; 36 s, too short for a final window after the last gust"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 36
dt_s: 0.01
commands:
  - {channel: theta, time_s: 2.0, size: 3.0}
  - {channel: theta, time_s: 8.0, size: -6.0}
  - {channel: theta, time_s: 14.0, size: 3.0}
controllers: [ndi, ndi+abc, ndi+abc_desired, snac_ndi, snac_ndi+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
atmosphere:
  gusts:
    - {time_s: 9.0, length_s: 3.0, w_fps: 15.0, u_fps: 0.0}
    - {time_s: 20.0, length_s: 2.0, w_fps: 0.0, u_fps: 6.0}
