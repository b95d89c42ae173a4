name: velocity_step
description: "Fig. 6: +1 normalised (25 ft/s) forward-velocity step at t = 1 s from trim, 40 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 40
dt_s: 0.01
commands:
  - {channel: U, time_s: 1.0, size: 25.0}
controllers: [ndi, snac_ndi, snac_ndi_sensed]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
# The paper scores against U_des = 192.8063 ft/s (+24 ft/s), not the commanded 193.8.
cost_reference: {U_fps: 192.8063, theta_deg: 1.907}
paper_jperf: {ndi: 2.5e5, snac_ndi: 1.633e5, snac_ndi_sensed: 1.633e5}
paper_notes:
  snac_ndi: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9). Within 2% of the paper (1.604e5 vs 1.633e5); the earlier offset reading (snac_ndi_offset: the model restarted at the aircraft's offset, the negative of the command) followed Table 3 row 2's trajectory instead and cost 2.09e5."
  snac_ndi_sensed: "Its cost is within 7% of the paper's, but its gains hunt after the step (kq switching every few steps, the elevator command chattering above 1 Hz: elevator_chatter_s 7.1 s > 5 fails it; docs/verdicts.md)."
