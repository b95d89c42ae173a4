# JSBSim c172p, identified from the FDM by `harness fit-model --jsbsim-model c172p --airspeed 168.9 --altitude 1000`.
# Do not edit by hand: rerun the command. How each number is found: aircraft_models/jsbsim/identify.py, docs/jsbsim.md.
# JSBSim 1.3.3. Its trim at the design condition: U 168.8938 ft/s, W 1.4503 ft/s,
# theta 0.4920 deg, elevator 4.1493 deg, thrust 222.566 lbf (throttle
# 0.6896).
# Identified over JSBSim's trims at [130.0, 145.0, 160.0, 175.0, 190.0, 200.0] ft/s x [1000.0, 2500.0, 4000.0, 5500.0, 7000.0, 8000.0] ft
# (1584 static samples; points JSBSim could not trim: none). Residuals per point:
#     130 ft/s   1000 ft: rms residual CL 2.9e-04, Cm 3.7e-04; CD on the trim line -7.0e-04
#     145 ft/s   1000 ft: rms residual CL 2.7e-04, Cm 2.2e-04; CD on the trim line +1.2e-04
#     160 ft/s   1000 ft: rms residual CL 4.1e-04, Cm 1.4e-04; CD on the trim line +1.9e-04
#     175 ft/s   1000 ft: rms residual CL 4.5e-04, Cm 1.4e-04; CD on the trim line +1.3e-04
#     190 ft/s   1000 ft: rms residual CL 8.6e-04, Cm 1.6e-04; CD on the trim line -1.5e-04
#     200 ft/s   1000 ft: rms residual CL 1.2e-03, Cm 1.7e-04; CD on the trim line -4.1e-04
#     130 ft/s   2500 ft: rms residual CL 3.4e-04, Cm 4.1e-04; CD on the trim line -7.3e-04
#     145 ft/s   2500 ft: rms residual CL 2.4e-04, Cm 1.9e-04; CD on the trim line +3.9e-05
#     160 ft/s   2500 ft: rms residual CL 4.0e-04, Cm 1.5e-04; CD on the trim line +2.5e-04
#     175 ft/s   2500 ft: rms residual CL 4.0e-04, Cm 1.4e-04; CD on the trim line +2.4e-04
#     190 ft/s   2500 ft: rms residual CL 7.2e-04, Cm 1.6e-04; CD on the trim line -1.0e-04
#     200 ft/s   2500 ft: rms residual CL 1.0e-03, Cm 1.7e-04; CD on the trim line -2.8e-04
#     130 ft/s   4000 ft: rms residual CL 4.0e-04, Cm 3.6e-04; CD on the trim line -2.9e-04
#     145 ft/s   4000 ft: rms residual CL 2.3e-04, Cm 2.0e-04; CD on the trim line -1.3e-05
#     160 ft/s   4000 ft: rms residual CL 3.6e-04, Cm 1.6e-04; CD on the trim line +3.3e-04
#     175 ft/s   4000 ft: rms residual CL 4.0e-04, Cm 1.4e-04; CD on the trim line +2.9e-04
#     190 ft/s   4000 ft: rms residual CL 6.2e-04, Cm 1.6e-04; CD on the trim line -9.6e-05
#     200 ft/s   4000 ft: rms residual CL 9.0e-04, Cm 1.6e-04; CD on the trim line -1.8e-04
#     130 ft/s   5500 ft: rms residual CL 3.9e-04, Cm 2.9e-04; CD on the trim line +1.1e-04
#     145 ft/s   5500 ft: rms residual CL 2.3e-04, Cm 2.5e-04; CD on the trim line -2.1e-04
#     160 ft/s   5500 ft: rms residual CL 3.2e-04, Cm 1.8e-04; CD on the trim line +3.2e-04
#     175 ft/s   5500 ft: rms residual CL 3.7e-04, Cm 1.3e-04; CD on the trim line +2.8e-04
#     190 ft/s   5500 ft: rms residual CL 5.2e-04, Cm 1.5e-04; CD on the trim line +2.6e-05
#     200 ft/s   5500 ft: rms residual CL 7.6e-04, Cm 1.6e-04; CD on the trim line -1.1e-04
#     130 ft/s   7000 ft: rms residual CL 4.7e-04, Cm 2.8e-04; CD on the trim line +5.7e-04
#     145 ft/s   7000 ft: rms residual CL 2.5e-04, Cm 3.1e-04; CD on the trim line -5.7e-04
#     160 ft/s   7000 ft: rms residual CL 2.8e-04, Cm 2.1e-04; CD on the trim line +1.9e-04
#     175 ft/s   7000 ft: rms residual CL 4.1e-04, Cm 1.4e-04; CD on the trim line +1.9e-04
#     190 ft/s   7000 ft: rms residual CL 4.3e-04, Cm 1.4e-04; CD on the trim line +1.7e-04
#     200 ft/s   7000 ft: rms residual CL 6.4e-04, Cm 1.6e-04; CD on the trim line -9.3e-05
#     130 ft/s   8000 ft: rms residual CL 4.4e-04, Cm 2.6e-04; CD on the trim line +7.4e-04
#     145 ft/s   8000 ft: rms residual CL 2.8e-04, Cm 3.6e-04; CD on the trim line -6.8e-04
#     160 ft/s   8000 ft: rms residual CL 2.6e-04, Cm 2.3e-04; CD on the trim line +4.2e-05
#     175 ft/s   8000 ft: rms residual CL 4.1e-04, Cm 1.4e-04; CD on the trim line +2.1e-04
#     190 ft/s   8000 ft: rms residual CL 4.0e-04, Cm 1.4e-04; CD on the trim line +2.4e-04
#     200 ft/s   8000 ft: rms residual CL 5.8e-04, Cm 1.7e-04; CD on the trim line -8.0e-05
name: c172p
description: "JSBSim c172p, identified over its trims at 130-200 ft/s, 1000-8000 ft, anchored at 168.9 ft/s, 1000 ft (harness fit-model)"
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

aero:                          # per radian; least squares over the grid (+- standard error)
  CL0: 0.2508024                # +- 3.6e-05
  CL_alpha: 5.315873           # +- 6.7e-04
  CL_alphadot: 1.699937        # the alpha-dot switch at the design trim
  CL_q: 3.9               # +- 3.1e-02
  CL_de: 0.427831              # +- 4.0e-04
  Cm0: 0.1075579                # +- 1.6e-05
  Cm_alpha: -1.912446          # +- 4.9e-04; includes the lift's arm about the cg
  Cm_alpha2: -0.917964          # +- 7.1e-03; the drag's arm: induced drag grows with alpha^2
  Cm_alphadot: -7.306418
  Cm_q: -12.51232              # +- 1.3e-02
  Cm_de: -1.067393              # +- 7.7e-04; without the prop wash...
  Cm_de_thrust: -7.50887       # +- 1.8e-02; ...which adds this times T / (qbar S)
  # drag along JSBSim's trim lines (every grid point): it absorbs the elevator's drag, which Eq. 2 lacks
  CD0: 0.02993031              # +- 1.9e-04
  CD_alpha: -0.2092479          # +- 1.4e-02
  CDK: 0.1188024              # +- 3.1e-03

actuators:
  elevator_rate_limit_dps: 200      # the c172p FCS has no rate limit: wide
  elevator_servo_wn_rad_s: 114.98     # nor a servo: fast
  elevator_servo_zeta: 0.74
  elevator_min_deg: -27.99472         # the FCS travel (27.99 deg up, 23 down)
  elevator_max_deg: 22.99566
  engine_time_constant_s: 0.6612004     # two equal lags fitted to the FDM's thrust step
  engine_lag_stages: 2      # (largest error of the fit: 1.21 lbf)
  thrust_min_lbf: 0
  thrust_max_lbf: 506.912         # full throttle at the design condition (propulsion: elsewhere)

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

# Eq. 13's weights for this aircraft's SNAC critic (the paper's Qc, with the thrust's Rc x6): with the
# paper's, the c172p's more effective thrust (G's thrust column 0.104 against 0.073) makes the critic's
# speed mode twice as fast as on the paper's aircraft (-0.28 /s against -0.15), and SNAC-NDI then asks for
# more thrust than NDI does (docs/snac.md, The c172p critic's weights). Eq. 42 keeps the paper's weights.
critic_weights:
  qc: [2.5, 0, 0, 2.5]
  rc: [2.5, 15]

# SNAC-NDI's gain floor flying this model (a scenario's snac_ndi.min_gains overrides it): ku at the critic's
# speed mode (0.146 /s), kq and ktheta at NDI's gains instead of half of them. This model's pitch is off the
# JSBSim FDM's, and without a corrector a pitch error at a steady state scales with 1/ktheta; the command back
# to the trim (each doublet's second step) is flown on the floor (docs/snac.md, The c172p critic's weights).
snac_ndi_min_gains: {ku: 0.14, kq: 1.0, ktheta: 2.0}

# The steady thrust's dT/dU at a held throttle (lbf per ft/s) and the full-throttle thrust (lbf), from the
# FDM's thrust map at every grid point (rows: altitudes; columns: airspeeds).
propulsion:
  airspeeds_fps: [130.0, 145.0, 160.0, 175.0, 190.0, 200.0]
  altitudes_ft: [1000.0, 2500.0, 4000.0, 5500.0, 7000.0, 8000.0]
  per_fps:
    - [-0.7513, -0.9650, -1.0039, -1.0388, -1.0681, -1.0679]
    - [-0.6932, -0.9161, -0.9592, -1.0006, -1.0212, -1.0431]
    - [-0.6279, -0.8300, -0.9195, -0.9594, -0.9841, -0.9990]
    - [-0.5707, -0.7451, -0.8552, -0.9067, -0.9207, -0.9340]
    - [-0.5046, -0.6539, -0.7962, -0.8495, -0.8667, -0.8736]
    - [-0.4123, -0.5635, -0.7075, -0.7585, -0.7609, -0.7575]
  max_lbf:
    - [506.53, 521.01, 515.31, 501.12, 479.64, 462.97]
    - [492.76, 501.55, 491.18, 477.71, 457.34, 441.48]
    - [471.34, 476.20, 465.42, 452.44, 432.87, 417.79]
    - [426.58, 438.02, 432.85, 419.62, 400.14, 385.81]
    - [377.40, 384.66, 383.81, 381.13, 366.06, 352.47]
    - [285.00, 284.00, 279.03, 271.82, 262.38, 254.97]

# The analytic plant's sane envelope (not part of the model: kept out of the content hash).
envelope:
  airspeed_min_fps: 40
  airspeed_max_fps: 450
  alpha_max_deg: 30
  theta_max_deg: 60
  q_max_dps: 120
