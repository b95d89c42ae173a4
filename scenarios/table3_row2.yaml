name: table3_row2
description: "Table 3 row 2: regulation from U0 = trim - U_max (143.9 ft/s), 45 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 45
dt_s: 0.01
initial_offset: {U_fps: -25.0}
controllers: [snac, snac_ndi, snac_ndi_sensed, ndi]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
paper_jperf: {snac: 9.2e4, snac_ndi: 1.0e5, snac_ndi_sensed: 1.0e5, ndi: 2.64e5}
paper_notes:
  snac_ndi: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9). kq and ktheta held at their floor 0.5/1.0 while the SNAC model pitches down as it gains speed; the sensed reading (snac_ndi_sensed) follows SNAC within 2%."
