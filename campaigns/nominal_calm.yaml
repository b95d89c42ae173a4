# Nominal flight over the commands a pilot gives: velocity and pitch doublets of both signs and
# varied width, from dispersed initial conditions, no failure.
#   harness campaign campaigns/nominal_calm.yaml --out runs/nominal_calm            (analytic plant)
#   harness campaign campaigns/nominal_calm.yaml --out runs/nominal_calm_jsbsim --plant jsbsim
name: nominal_calm
description: "Velocity and pitch doublets of both signs from dispersed initial conditions, no failure, in calm air (the calm-air criteria: settling, overshoot, steady-state error, limit cycles)"
scenario: nominal_calm_base.yaml
samples: 200
seed: 11
sampling: random
dispersions:
  commands.0.size: {uniform: [-15, 15]}                        # U doublet, ft/s, either sign
  commands.1.size: {follow: {path: commands.0.size, scale: -1}}
  commands.1.time_s: {uniform: [4, 9]}                          # its width: 3 to 8 s
  commands.2.size: {uniform: [-3, 3]}                           # pitch doublet, deg, either sign
  commands.3.size: {follow: {path: commands.2.size, scale: -1}}
  commands.3.time_s: {uniform: [14, 20]}
  initial_offset.U_fps: {normal: {mean: 0, sigma: 3, low: -10, high: 10}}
  initial_offset.W_fps: {normal: {mean: 0, sigma: 1, low: -3, high: 3}}
  initial_offset.Q_dps: {normal: {mean: 0, sigma: 0.5, low: -2, high: 2}}
  initial_offset.theta_deg: {normal: {mean: 0, sigma: 0.5, low: -2, high: 2}}
  sensors.2.noise_sigma: {uniform: [0.0, 0.1]}                 # Q noise, deg/s (light turbulence and the other sensors' noise: nominal_base.yaml)
  sensors.3.noise_sigma: {uniform: [0.0, 0.05]}                # theta noise, deg
