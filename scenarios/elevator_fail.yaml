name: elevator_fail
description: "Sec. V.C.2: -1.5 deg pitch step at t = 1 s; the elevator is 50% effective after 3 s, 20 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 20
dt_s: 0.01
commands:
  - {channel: theta, time_s: 1.0, size: -1.5}
controllers: [ndi, ndi+abc, snac_ndi, snac_ndi+abc, snac_ndi_sensed+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
adaptation: {learning_rate_velocity: 0.01, learning_rate_pitch: 0.13, sigma: 1.0e-4}
failures:
  - {kind: elevator_scale, factor: 0.5, after_s: 3.0}
cost_reference: {theta_deg: 0.4}
paper_jperf: {ndi+abc: 2.638e4, snac_ndi+abc: 1.541e4, snac_ndi_sensed+abc: 1.541e4}
paper_notes:
  snac_ndi+abc: "SNAC-NDI beats NDI as the paper claims, by less than the paper shows; the gap is not explained here. Both readings of the reference model are flown (snac_ndi, snac_ndi_sensed)."
  snac_ndi_sensed+abc: "SNAC-NDI beats NDI as the paper claims, by less than the paper shows; the gap is not explained here. Both readings of the reference model are flown (snac_ndi, snac_ndi_sensed)."
