# Roskam's Airplane A (Cessna 182), cruise: the paper's "aircraft A" (its ref. [32]).
# Angles inside the coefficients are radians. See docs/interpretation.md for the
# evidence behind every choice marked "interpretation".
name: cessna182
description: "Roskam Airplane A (Cessna 182), cruise, 1000 ft; the paper's analytic plant"
source: "Roskam, Airplane Flight Dynamics Part I, Appendix B, Airplane A; paper Table 1-2"

mass:
  weight_lbf: 2650.0          # W
  g_fps2: 32.174              # standard gravity
  iyy_slugft2: 1346.0         # pitch moment of inertia

geometry:
  wing_area_ft2: 174.0        # S
  chord_ft: 4.9               # mean aerodynamic chord
  thrust_offset_ft: 0.0       # dT, thrust line to aerodynamic-centre line (paper: 0)
  thrust_angle_deg: 0.0       # phi_T (paper: 0)

aero:                          # all derivatives per radian
  CL0: 0.307
  CL_alpha: 4.41
  CL_alphadot: 1.7
  CL_q: 3.9
  CL_de: 0.43
  Cm0: 0.04
  Cm_alpha: -0.613
  Cm_alphadot: -7.27
  Cm_q: -12.4
  Cm_de: -1.122
  # Drag polar CD = CD0 + CDK (CL0 + CL_alpha alpha)^2. Not given by the paper
  # (interpretation): fitted to the paper's quoted steady states (Table 1 thrust,
  # 315 lbf at 192.8 ft/s, 284.6 lbf at 184.7 ft/s, 145.7 lbf at theta 0.4 deg).
  CD0: 0.028103
  CDK: 0.044687

actuators:
  elevator_rate_limit_dps: 4.0        # rate limiter ahead of the servo (paper Sec. V)
  elevator_servo_wn_rad_s: 18.3       # Eq. 40: the paper prints "18.3 Hz"; read as rad/s (interpretation)
  elevator_servo_zeta: 0.74           # Eq. 40
  elevator_min_deg: -25.0             # travel limits (Roskam Airplane A: about +/-25 deg)
  elevator_max_deg: 25.0
  engine_time_constant_s: 0.25        # Eq. 41
  thrust_min_lbf: 0.0                 # a propeller engine produces no negative thrust here
  thrust_max_lbf: 500.0               # interpretation: reproduces the Fig. 6 NDI saturation

# Table 2: the normalisation of Eqs. 3-5, about the design trim.
normalisation:
  U_max_fps: 25.0
  W_max_fps: 4.17
  Q_max_dps: 0.154
  theta_max_deg: 1.49
  elevator_max_deg: 0.831
  thrust_max_lbf: 151.21

# The flight condition the paper designs at (Sec. V): 100 kt TAS at 1000 ft.
design_condition:
  airspeed_fps: 168.9
  altitude_ft: 1000.0

# The analytic plant's sane envelope (not part of the model: kept out of the content hash).
envelope:
  airspeed_min_fps: 40.0
  airspeed_max_fps: 450.0
  alpha_max_deg: 30.0
  theta_max_deg: 60.0
  q_max_dps: 120.0
