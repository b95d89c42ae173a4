name: table3_row4
description: "Table 3 row 4: regulation from U0 = trim + U_max (193.8 ft/s), 45 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 45
dt_s: 0.01
initial_offset: {U_fps: 25.0}
controllers: [ndi]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
# the paper's Table 3 (SNAC 1.0e4, SNAC-NDI 1.57e4, NDI 3.357e4)
paper_jperf: {ndi: 3.357e4}
paper_notes:
  ndi: "Row 4 starts twice as far off trim as row 1 and must cost about 4x it (here 3.5x); the paper prints it at half of row 1, almost surely a misprinted exponent (docs/interpretation.md, 7)."
