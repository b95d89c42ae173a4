name: table3_row1
description: "Table 3 row 1: regulation from U0 = trim + 0.5 U_max (181.4 ft/s), 45 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 45
dt_s: 0.01
initial_offset: {U_fps: 12.5}
controllers: [snac, snac_ndi, snac_ndi_sensed, ndi]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
paper_jperf: {snac: 2.443e4, snac_ndi: 2.52e4, snac_ndi_sensed: 2.52e4, ndi: 7.073e4}
paper_notes:
  snac_ndi: "Sec. III.C step 3 as written (the model starts at the commanded point and SNAC regulates it to trim), gains clipped to 0.5 per step and floored at 0.1/0.5/1.0 (docs/interpretation.md, 9). kq and ktheta held at their floor 0.5/1.0 while the SNAC model pitches up as it bleeds speed (NDI's law could follow it only with negative pitch gains); with the paper's bare k > 0 test they sink towards 0 and the cost is 6.4e4 (benchmarks/snac_ndi_scan.py gain-rule --floor 0)."
