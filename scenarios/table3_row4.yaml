name: table3_row4
description: "Table 3 row 4: regulation from U0 = trim + U_max (193.8 ft/s), 45 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 45
dt_s: 0.01
initial_offset: {U_fps: 25.0}
controllers: [snac, snac_ndi, snac_ndi_sensed, ndi]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
paper_jperf: {snac: 1.0e4, snac_ndi: 1.57e4, snac_ndi_sensed: 1.57e4, ndi: 3.357e4}
paper_notes:
  snac: "Row 4 starts twice as far off trim as row 1 and must cost about 4x it; the paper prints every row-4 cost below row 1's, almost surely misprinted exponents (docs/interpretation.md, 7)."
  snac_ndi: "Row 4 starts twice as far off trim as row 1 and must cost about 4x it; the paper prints every row-4 cost below row 1's, almost surely misprinted exponents (docs/interpretation.md, 7)."
  snac_ndi_sensed: "Row 4 starts twice as far off trim as row 1 and must cost about 4x it; the paper prints every row-4 cost below row 1's, almost surely misprinted exponents (docs/interpretation.md, 7)."
  ndi: "Row 4 starts twice as far off trim as row 1 and must cost about 4x it; the paper prints every row-4 cost below row 1's, almost surely misprinted exponents (docs/interpretation.md, 7)."
