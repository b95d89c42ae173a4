name: engine_fail
description: "Sec. V.C.1: +16.8 ft/s velocity step at t = 1 s; the engine gives 66% of its thrust after 5 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 40
dt_s: 0.01
commands:
  - {channel: U, time_s: 1.0, size: 16.8}
# The paper flies the adaptive controllers here ("the same ABC adaptation is used for both"); without
# adaptation the thrust loss leaves a speed error of 8-10 ft/s, a verdict failure (fly ndi or snac_ndi to see it).
controllers: [ndi+abc, ndi+abc_desired, snac_ndi+abc, snac_ndi+abc_desired, snac_ndi_sensed+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
adaptation: {learning_rate_velocity: 0.01, learning_rate_pitch: 0.13, sigma: 1.0e-4}
failures:
  - {kind: thrust_scale, factor: 0.66, after_s: 5.0}
# The paper scores against U_des = 184.6963 ft/s (+15.9 ft/s), not the commanded +16.8.
cost_reference: {U_fps: 184.6963, theta_deg: 1.907}
paper_jperf: {ndi+abc: 1.313e5, ndi+abc_desired: 1.313e5, snac_ndi+abc: 6.468e4, snac_ndi+abc_desired: 6.468e4, snac_ndi_sensed+abc: 6.468e4}
paper_notes:
  ndi+abc: "'+abc' is the bias corrector whose modelling error is formed from the accelerations the controllers' model predicts for its commands passed through the actuators it knows (docs/interpretation.md, 11; here, as for the achieved-controls corrector '+abc_achieved', the modelled surface is the analytic plant's); '+abc_desired' is Eq. (39) as the paper writes it. The command (+16.8 ft/s, as the text says) and the paper's cost reference (+15.9 ft/s) disagree; with a 15.9 ft/s command the cost is about 0.94 of the paper's."
  ndi+abc_desired: "The paper's corrector as written. The command (+16.8 ft/s) and the paper's cost reference (+15.9 ft/s) disagree."
  snac_ndi+abc: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9). Within 6% of the paper (6.85e4 vs 6.468e4); before the restart fix (offset reading, reject rule) 8.33e4."
  snac_ndi+abc_desired: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9). With the paper's corrector as written."
  snac_ndi_sensed+abc: "With the default corrector the sensed reading reaches the command (6.25e4) but oscillates on the way: from about 2 s (the speed command is at 1 s, before the thrust loss at 5 s) to about 15 s its gains hunt (kq jumps between 0.5 and 8-14 every few steps) and the elevator command chatters at 3.4 Hz, 0.76 deg peak to peak in its first second and 0.2-0.3 deg from 3 to 12 s, with the pitch rate following (0.1-0.5 deg/s peak to peak); it has died out by the final window, but elevator_chatter_s 7.4 s > 5 fails the verdict (docs/verdicts.md). With the paper's corrector (Eq. 39 as written) its kq of 5-7 behind the 4 deg/s rate limit made the pitch loop limit-cycle (theta 5-6 deg peak to peak)."
