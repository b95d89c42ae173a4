name: turbulence
description: "Holding trim in a 10 ft/s headwind, moderate Dryden turbulence (MIL-F-8785C at 1000 ft) and a 1-cosine vertical gust at t = 5 s"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 30
dt_s: 0.01
seed: 0
controllers: [ndi, ndi+abc]
atmosphere:
  wind: {headwind_fps: 10.0, vertical_fps: 0.0}
  gusts:
    - {time_s: 5.0, length_s: 2.0, w_fps: 6.0, u_fps: 0.0}
  turbulence: {model: dryden, intensity: moderate}
