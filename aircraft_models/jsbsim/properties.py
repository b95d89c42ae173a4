"""Every JSBSim property the adapter reads or writes, and the aircraft it knows."""
from __future__ import annotations

from .failures import ALPHADOT_SWITCH, CM_ALPHA_ARM, FAILURE_PROPERTIES

__all__ = ["DEFAULT_MODEL", "GUST_FRAME_BODY", "IYY_LEVER_IN", "PROPERTIES", "TURB_TYPE_TUSTIN"]

DEFAULT_MODEL = "c172p"

#: every JSBSim property the adapter reads or writes, by role
PROPERTIES: dict[str, str] = {
    # longitudinal state and accelerations (reads)
    "U": "velocities/u-fps", "W": "velocities/w-fps", "Q": "velocities/q-rad_sec",
    "theta": "attitude/theta-rad", "Udot": "accelerations/udot-ft_sec2", "Wdot": "accelerations/wdot-ft_sec2",
    "Qdot": "accelerations/qdot-rad_sec2",
    # lateral state (reads)
    "V": "velocities/v-fps", "P": "velocities/p-rad_sec", "R": "velocities/r-rad_sec",
    "phi": "attitude/phi-rad", "psi": "attitude/psi-rad", "beta": "aero/beta-rad",
    "altitude": "position/h-sl-ft", "lat": "position/lat-geod-rad", "lon": "position/long-gc-rad",
    # achieved controls (reads)
    "elevator_pos": "fcs/elevator-pos-rad", "thrust": "propulsion/engine/thrust-lbs",
    # commands (writes)
    "elevator_cmd": "fcs/elevator-cmd-norm", "pitch_trim": "fcs/pitch-trim-cmd-norm",
    "throttle_cmd": "fcs/throttle-cmd-norm", "aileron_cmd": "fcs/aileron-cmd-norm",
    "rudder_cmd": "fcs/rudder-cmd-norm", "engine_running": "propulsion/set-running",
    "do_trim": "simulation/do_simple_trim",
    # initial conditions (writes)
    "ic_h": "ic/h-sl-ft", "ic_lat": "ic/lat-geod-rad", "ic_lon": "ic/long-gc-rad",
    "ic_vt": "ic/vt-fps", "ic_gamma": "ic/gamma-deg",
    "ic_u": "ic/u-fps", "ic_v": "ic/v-fps", "ic_w": "ic/w-fps",
    "ic_p": "ic/p-rad_sec", "ic_q": "ic/q-rad_sec", "ic_r": "ic/r-rad_sec",
    "ic_phi": "ic/phi-rad", "ic_theta": "ic/theta-rad", "ic_psi": "ic/psi-true-rad",
    # failures and switches of the generated copy (writes), and what measuring Cm_alpha's arm part reads
    **{kind: prop for kind, prop in FAILURE_PROPERTIES.items()},
    "cm_alpha_arm": CM_ALPHA_ARM, "alphadot_switch": ALPHADOT_SWITCH,
    "m_aero": "moments/m-aero-lbsft", "qbar": "aero/qbar-psf", "area": "metrics/Sw-sqft", "chord": "metrics/cbarw-ft",
    # atmosphere (writes) and the air-relative velocities (reads)
    "wind_north": "atmosphere/wind-north-fps", "wind_east": "atmosphere/wind-east-fps",
    "wind_down": "atmosphere/wind-down-fps", "turb_type": "atmosphere/turb-type",
    "turb_severity": "atmosphere/turbulence/milspec/severity",
    "turb_w20": "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps", "turb_seed": "atmosphere/randomseed",
    "gust_startup": "atmosphere/cosine-gust/startup-duration-sec",
    "gust_steady": "atmosphere/cosine-gust/steady-duration-sec",
    "gust_end": "atmosphere/cosine-gust/end-duration-sec", "gust_magnitude": "atmosphere/cosine-gust/magnitude-ft_sec",
    "gust_frame": "atmosphere/cosine-gust/frame", "gust_x": "atmosphere/cosine-gust/X-velocity-ft_sec",
    "gust_y": "atmosphere/cosine-gust/Y-velocity-ft_sec", "gust_z": "atmosphere/cosine-gust/Z-velocity-ft_sec",
    "gust_start": "atmosphere/cosine-gust/start",
    "U_aero": "velocities/u-aero-fps", "W_aero": "velocities/w-aero-fps",
    # mass properties (reads), for the mass and inertia faults
    "weight": "inertia/weight-lbs", "iyy": "inertia/iyy-slugs_ft2",
    "cg_x": "inertia/cg-x-in", "cg_y": "inertia/cg-y-in", "cg_z": "inertia/cg-z-in",
}
IYY_LEVER_IN = 120.0  # lever of the point-mass pair that changes Iyy, in
TURB_TYPE_TUSTIN = 4  # FGWinds ttTustin: Dryden spectrum, MIL-F-8785C parameters
GUST_FRAME_BODY = 1  # FGWinds gfBody


