name: sensor_noise
description: "Theta step of 2 deg at t = 1 s flown through imperfect sensors: noisy, biased, delayed and quantised signals (the plant keeps the true state)"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 20
dt_s: 0.01
seed: 0
commands:
  - {channel: theta, time_s: 1.0, size: 2.0}
controllers: [ndi, ndi+abc]
sensors:
  - {signal: U, noise_sigma: 0.2, quantum: 0.1}        # ft/s
  - {signal: Q, noise_sigma: 0.05, bias: 0.1}          # deg/s
  - {signal: theta, delay_s: 0.02, quantum: 0.01}      # s, deg
  - {signal: Qdot, noise_sigma: 0.2, after_s: 5.0}     # deg/s^2
