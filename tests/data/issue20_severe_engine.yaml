name: issue20_severe_engine
description: "Issue 20, case 2: severe Dryden turbulence from 0 s, the engine at 50% of its thrust from 5 s and a +2 deg pitch step at 2 s; 40 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 40
dt_s: 0.01
seed: 0
commands:
  - {channel: theta, time_s: 2.0, size: 2.0}
controllers: [ndi, ndi+abc, snac_ndi, snac_ndi+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
failures:
  - {kind: thrust_scale, factor: 0.5, after_s: 5.0}
atmosphere:
  turbulence: {model: dryden, intensity: severe}
