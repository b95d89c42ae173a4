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
  snac_ndi: "Integrated reference model (step 3 read literally): the SNAC model pitches up while it bleeds speed, which NDI's theta -> trim law can follow only with negative pitch gains; the Hurwitz check refuses them and kq, ktheta sink to about 0.08, so the aircraft's pitch wanders. The sensed reading (snac_ndi_sensed) follows SNAC within 10%."
