name: table3_row1
description: "Table 3 row 1: regulation from U0 = trim + 0.5 U_max (181.4 ft/s), 45 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 45
dt_s: 0.01
initial_offset: {U_fps: 12.5}
controllers: [ndi]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
# the paper's Table 3 (SNAC 2.443e4, SNAC-NDI 2.52e4, NDI 7.073e4)
paper_jperf: {ndi: 7.073e4}
