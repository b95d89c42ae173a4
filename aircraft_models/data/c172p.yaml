# JSBSim c172p, identified from the FDM by `harness fit-model --jsbsim-model c172p --airspeed 168.9 --altitude 1000`.
# Do not edit by hand: rerun the command. How each number is found: aircraft_models/jsbsim/identify.py, docs/jsbsim.md.
# JSBSim's trim here: U 168.8938 ft/s, W 1.4503 ft/s, theta 0.4920 deg,
# elevator 4.1493 deg, thrust 222.566 lbf (throttle 0.6896).
name: c172p
description: "JSBSim c172p, identified about its trim at 168.9 ft/s, 1000 ft (harness fit-model)"
source: "harness fit-model --jsbsim-model c172p --airspeed 168.9 --altitude 1000"
jsbsim_model: c172p

mass:
  weight_lbf: 1874.773          # mass (inertia/mass-slugs) times g_fps2
  g_fps2: 32.08459              # effective gravity balancing the trim (Earth rotates; gravitation 32.1957)
  iyy_slugft2: 1384.263          # inertia/iyy-slugs_ft2 with the pilot and fuel

geometry:
  wing_area_ft2: 174
  chord_ft: 4.9
  thrust_offset_ft: -0.9282813    # -M_prop/T: thrust line below the cg pitches nose up
  thrust_angle_deg: 0

aero:                          # per radian; CL, Cm from the FDM's lift and moment about the cg
  CL0: 0.2501954                # intercepts make the model exact at the trim
  CL_alpha: 5.310578
  CL_alphadot: 1.699937
  CL_q: 3.9
  CL_de: 0.43
  Cm0: 0.1074766
  Cm_alpha: -1.935652          # includes the lift's arm about the cg
  Cm_alphadot: -7.306418
  Cm_q: -12.46734
  Cm_de: -1.356199              # includes prop wash at the trim thrust
  # drag polar fitted along JSBSim's trim line 140-200 ft/s, through the design trim
  CD0: 0.03341027
  CDK: 0.06218726

actuators:
  elevator_rate_limit_dps: 200      # the c172p FCS has no rate limit: wide
  elevator_servo_wn_rad_s: 114.98     # nor a servo: fast
  elevator_servo_zeta: 0.74
  elevator_min_deg: -27.99472         # the FCS travel (28 deg up, 23 down, gain 0.01745)
  elevator_max_deg: 22.99566
  engine_time_constant_s: 1.375519     # first-order fit to the FDM's thrust step response
  thrust_min_lbf: 0
  thrust_max_lbf: 506.912         # full throttle at the trim airspeed

# Table 2's scales, as for cessna182 (same flight condition): gains stay comparable.
normalisation:
  U_max_fps: 25
  W_max_fps: 4.17
  Q_max_dps: 0.154
  theta_max_deg: 1.49
  elevator_max_deg: 0.831
  thrust_max_lbf: 151.21

design_condition:
  airspeed_fps: 168.9
  altitude_ft: 1000

# The analytic plant's sane envelope (not part of the model: kept out of the content hash).
envelope:
  airspeed_min_fps: 40.0
  airspeed_max_fps: 450.0
  alpha_max_deg: 30.0
  theta_max_deg: 60.0
  q_max_dps: 120.0
