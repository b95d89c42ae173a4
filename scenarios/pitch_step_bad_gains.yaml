name: pitch_step_bad_gains
description: "Fig. 7: -1 normalised (-1.49 deg) pitch step at t = 1 s with the marginal gains 0.13/5/8, 45 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 45
dt_s: 0.01
commands:
  - {channel: theta, time_s: 1.0, size: -1.49}
controllers: [ndi, snac_ndi, snac_ndi_sensed]
gains: {ku: 0.13, kq: 5.0, ktheta: 8.0}
# The paper scores against theta_des = 0.4 deg, not the commanded 0.418 deg.
cost_reference: {theta_deg: 0.4}
paper_jperf: {ndi: 4.809e4, snac_ndi: 1.654e4, snac_ndi_sensed: 1.654e4}
paper_notes:
  ndi: "NDI settles into a rate-limited limit cycle (theta 0.17 deg, elevator 0.93 deg peak to peak, unchanged from 60 to 150 s), so, as the paper says, its cost grows without bound; over 45 s the paper's larger oscillation (Fig. 7) costs more."
  snac_ndi: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9). SNAC-NDI moves kq, ktheta off the marginal 5/8 within seconds and settles; it costs less than the paper's (1.2e4 vs 1.654e4) because our NDI's Fig. 7 oscillation is smaller than the paper's."
  snac_ndi_sensed: "SNAC-NDI beats NDI as the paper claims; it costs less than the paper's because our NDI's Fig. 7 oscillation is smaller."
