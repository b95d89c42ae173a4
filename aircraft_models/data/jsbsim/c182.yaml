# How the JSBSim adapter flies and identifies the c182 (aircraft_models/jsbsim/settings.py, docs/jsbsim.md).
model: c182

adapter:
  fdm_rate_hz: 120.0              # JSBSim's nominal rate: FDM step dt / ceil(dt * 120), 5 ms at dt 0.01 s
  map_throttle_step: 0.025        # thrust map: throttle 0..1 by this step...
  map_airspeed_min_fps: 100.0     # ...forward airspeed over this range...
  map_airspeed_max_fps: 250.0
  map_airspeed_step_fps: 10.0     # ...by this step
  map_thrust_step_lbf: 2.5        # grid of the inverted map
  map_march_dt_s: 0.02            # engine marching step after JSBSim's steady-state guess
  map_march_tol_lbf: 0.01         # steady when the thrust changes less than this per march step...
  map_march_calm_steps: 3         # ...for this many steps in a row
  map_march_max_steps: 400
  k_phi: 4.0                      # lateral hold: aileron (norm) per rad of bank
  k_phi_integral: 1.0             # per rad s: removes the bank a changed propeller torque leaves
  k_p: 1.0                        # per rad/s of roll rate
  k_beta: 8.0                     # rudder (norm) per rad of sideslip
  k_r: 2.0                        # per rad/s of yaw rate
  reset_match_tol: 1.0e-9         # initial state within this of the trim: no re-initialisation

identification:                   # harness fit-model (aircraft_models/jsbsim/identify.py)
  alpha_offsets_deg: [-1.0, -0.5, 0.0, 0.5, 1.0]
  q_offsets_dps: [-2.0, 0.0, 2.0]
  elevator_offsets_deg: [-2.0, 0.0, 2.0]
  grid_airspeeds_fps: [130.0, 145.0, 160.0, 175.0, 190.0, 200.0]   # trims identified (the envelope)...
  grid_altitudes_ft: [1000.0, 2500.0, 4000.0, 5500.0, 7000.0, 8000.0]  # ...at these altitudes
  alphadot_probe_elevator_deg: 5.0   # an elevator offset whose accelerations give alpha-dot
  engine_step_lbf: 60.0              # thrust step for the engine time constant
  engine_step_s: 4.0
  fdm_dt_s: 0.005
  rate_limit_dps: 200.0              # "no limiter": the c182 FCS has none
  servo_wn_rad_s: 114.98             # nor a servo: fast enough to be invisible
  servo_zeta: 0.74

envelope:                         # leaving it ends a run as "diverged"
  airspeed_min_fps: 40.0
  airspeed_max_fps: 450.0
  alpha_max_deg: 30.0
  theta_max_deg: 60.0
  q_max_dps: 120.0
