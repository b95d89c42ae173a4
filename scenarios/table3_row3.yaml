name: table3_row3
description: "Table 3 row 3: regulation from U0 = trim + 0.5 U_max, W0, Q0, theta0 = trim + 0.2 of their Table 2 scales, 45 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 45
dt_s: 0.01
initial_offset: {U_fps: 12.5, W_fps: 0.834, Q_dps: 0.0308, theta_deg: 0.298}
controllers: [snac, snac_ndi, snac_ndi_sensed, ndi]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
paper_jperf: {snac: 2.383e4, snac_ndi: 2.392e4, snac_ndi_sensed: 2.392e4, ndi: 5.895e4}
paper_notes:
  snac_ndi: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9). Below the paper's value and below SNAC's: the gains follow the model's pitch recovery."
