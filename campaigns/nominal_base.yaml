name: nominal
description: "Nominal flight, no failure: a velocity doublet then a pitch doublet from a perturbed trim, in light turbulence, through noisy sensors (the base of campaigns/nominal.yaml)"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 40                 # the last command is at most at 20 s: a 10 s final window after 10 s to settle
dt_s: 0.01
initial_offset: {U_fps: 0, W_fps: 0, Q_dps: 0, theta_deg: 0}
commands:                      # each doublet is two opposite steps; campaigns/nominal.yaml disperses them
  - {channel: U, time_s: 1.0, size: 10.0}
  - {channel: U, time_s: 7.0, size: -10.0}
  - {channel: theta, time_s: 12.0, size: 2.0}
  - {channel: theta, time_s: 17.0, size: -2.0}
controllers: [ndi, ndi+abc, snac_ndi, snac_ndi+abc, snac_ndi_sensed+abc]
gains: {ku: 0.2, kq: 1.0, ktheta: 2.0}
adaptation: {learning_rate_velocity: 0.01, learning_rate_pitch: 0.13, sigma: 1.0e-4}
seed: 0                        # each campaign sample gets its own
atmosphere:
  turbulence: {model: dryden, intensity: light}   # MIL-F-8785C light turbulence at 1000 ft
sensors:                       # light noise on every signal the controllers read
  - {signal: U, noise_sigma: 0.1}        # ft/s
  - {signal: W, noise_sigma: 0.1}        # ft/s
  - {signal: Q, noise_sigma: 0.05}       # deg/s
  - {signal: theta, noise_sigma: 0.02}   # deg
  - {signal: Udot, noise_sigma: 0.1}     # ft/s^2
  - {signal: Qdot, noise_sigma: 0.2}     # deg/s^2
