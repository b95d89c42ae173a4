name: elevator_fail
description: "Sec. V.C.2: -1.5 deg pitch step at t = 1 s; the elevator is 50% effective after 3 s, 20 s"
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
  - {kind: elevator_scale, factor: 0.5, after_s: 3.0}
cost_reference: {theta_deg: 0.4}
paper_jperf: {ndi+abc: 2.638e4, ndi+abc_desired: 2.638e4, snac_ndi+abc: 1.541e4, snac_ndi+abc_desired: 1.541e4, snac_ndi_sensed+abc: 1.541e4}
paper_notes:
  ndi+abc: "'+abc' is the bias corrector whose modelling error is formed from the accelerations the controllers' model predicts for its commands passed through the actuators it knows (docs/interpretation.md, 11; here, as for the achieved-controls corrector '+abc_achieved', the modelled surface is the analytic plant's); '+abc_desired' is Eq. (39) as the paper writes it. It costs 19% more than the paper's here (3.14e4): it learns the elevator's lost effectiveness as the surface moves, not the lag behind the rate limit, so it corrects a little later; the paper's corrector as written reproduces the paper to 1% (ndi+abc_desired)."
  ndi+abc_desired: "The paper's corrector as written: within 1% of the paper."
  snac_ndi+abc: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9)."
  snac_ndi+abc_desired: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9). With the paper's corrector as written."
  snac_ndi_sensed+abc: "The sensed reading with the default corrector; with the paper's corrector it limit-cycles (theta 40 deg peak to peak, docs/interpretation.md, 11)."
