name: cm_alpha_error
description: "Sec. V.C.3: -1.5 deg pitch step at t = 1 s; the controllers' model has Cm_alpha = 50% of the true value, 20 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 20
dt_s: 0.01
commands:
  - {channel: theta, time_s: 1.0, size: -1.5}
controllers: [ndi, ndi+abc, ndi+abc_desired, snac_ndi, snac_ndi+abc, snac_ndi+abc_desired, snac_ndi_sensed+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
adaptation: {learning_rate_velocity: 0.01, learning_rate_pitch: 0.13, sigma: 1.0e-4}
failures:
  - {kind: cm_alpha_estimate, factor: 0.5, after_s: 0.0}
cost_reference: {theta_deg: 0.4}
paper_jperf: {ndi+abc: 1.656e4, ndi+abc_desired: 1.656e4, snac_ndi+abc: 1.277e4, snac_ndi+abc_desired: 1.277e4, snac_ndi_sensed+abc: 1.277e4}
paper_notes:
  ndi+abc: "'+abc' is the bias corrector whose modelling error is formed from the accelerations the controllers' model predicts for its commands passed through the actuators it knows (docs/interpretation.md, 11; here, as for the achieved-controls corrector '+abc_achieved', the modelled surface is the analytic plant's); '+abc_desired' is Eq. (39) as the paper writes it. Unexplained gap (+39%): the Cm_alpha error biases the pitch inversion from t = 0, so the corrector learns it before the step; the slow pitch mode of the eq34 gains (time constant about 5 s) dominates the cost after it."
  ndi+abc_desired: "The paper's corrector as written; the same unexplained gap as ndi+abc."
  snac_ndi+abc: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9)."
  snac_ndi+abc_desired: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9). With the paper's corrector as written."
  snac_ndi_sensed+abc: "The sensed reading with the default corrector; with the paper's corrector it limit-cycles (elevator command +-250 deg, docs/interpretation.md, 11)."
