name: engine_fail
description: "Sec. V.C.1: +16.8 ft/s velocity step at t = 1 s; the engine gives 66% of its thrust after 5 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 40
dt_s: 0.01
commands:
  - {channel: U, time_s: 1.0, size: 16.8}
controllers: [ndi, ndi+abc, snac_ndi, snac_ndi+abc, snac_ndi_sensed+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
adaptation: {learning_rate_velocity: 0.01, learning_rate_pitch: 0.13, sigma: 1.0e-4}
failures:
  - {kind: thrust_scale, factor: 0.66, after_s: 5.0}
# The paper scores against U_des = 184.6963 ft/s (+15.9 ft/s), not the commanded +16.8.
cost_reference: {U_fps: 184.6963, theta_deg: 1.907}
paper_jperf: {ndi+abc: 1.313e5, snac_ndi+abc: 6.468e4, snac_ndi_sensed+abc: 6.468e4}
paper_notes:
  ndi+abc: "The command (+16.8 ft/s, as the text says) and the paper's cost reference (+15.9 ft/s) disagree; with a 15.9 ft/s command the cost is 1.237e5 (0.94 of the paper's), scored against the commanded 185.6 ft/s 1.377e5 (1.05)."
  snac_ndi+abc: "SNAC-NDI beats NDI as the paper claims, by less than the paper shows; the gap is not explained here. Both readings of the reference model are flown (snac_ndi, snac_ndi_sensed)."
  snac_ndi_sensed+abc: "The sensed reading raises kq to 5-7 (an effective pitch-rate gain near 50 /s behind the 4 deg/s rate limiter); with the bias corrector's per-sample pitch learning rate the pitch loop then oscillates (theta 5-6 deg peak to peak at the end, pitch weight up to 2000 deg/s^2). The integrated reading keeps kq near 1 and does not."
