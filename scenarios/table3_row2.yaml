name: table3_row2
description: "Table 3 row 2: regulation from U0 = trim - U_max (143.9 ft/s), 45 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 45
dt_s: 0.01
initial_offset: {U_fps: -25.0}
controllers: [ndi]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
# the paper's Table 3 (SNAC 9.2e4, SNAC-NDI 1.0e5, NDI 2.64e5)
paper_jperf: {ndi: 2.64e5}
