name: cm_alpha_error
description: "Sec. V.C.3: -1.5 deg pitch step at t = 1 s; the controllers' model has Cm_alpha = 50% of the true value, 20 s"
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
  - {kind: cm_alpha_estimate, factor: 0.5, after_s: 0.0}
cost_reference: {theta_deg: 0.4}
paper_jperf: {ndi+abc: 1.656e4, snac_ndi+abc: 1.277e4, snac_ndi_sensed+abc: 1.277e4}
paper_notes:
  ndi+abc: "Unexplained. The Cm_alpha error biases the pitch inversion from t = 0, so the bias corrector learns it before the step; the slow pitch mode of the eq34 gains (time constant about 5 s) dominates the cost after it."
  snac_ndi+abc: "SNAC-NDI beats NDI as the paper claims, by less than the paper shows; the gap is not explained here. Both readings of the reference model are flown (snac_ndi, snac_ndi_sensed)."
  snac_ndi_sensed+abc: "The sensed reading raises kq to 5-7 (an effective pitch-rate gain near 50 /s behind the 4 deg/s rate limiter); with the bias corrector's per-sample pitch learning rate the pitch loop then oscillates (theta 5-6 deg peak to peak at the end, pitch weight up to 2000 deg/s^2). The integrated reading keeps kq near 1 and does not."
