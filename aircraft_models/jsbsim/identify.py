"""Model identification: the analytic model (Eqs. 1-2) of a JSBSim aircraft, identified from the FDM.

The coefficients come from JSBSim's own outputs around its full trim at the
design condition, on a sandboxed copy of the aircraft whose alpha-dot terms can
be switched off (``ident/alphadot-scale``, see :mod:`.failures`):

- **Static lift and pitching moment**: the state is set (initial conditions,
  ``run_ic``, no time step) on a grid of angle of attack, pitch rate and
  elevator about the trim at the trim airspeed, alpha-dot terms off; the
  FDM's wind-axis lift and its aerodynamic pitching moment about the centre of
  gravity give CL and Cm. Least squares on the deviations from the trim sample
  gives the derivatives; CL0 and Cm0 then make the model exact at the trim.
- **Alpha-dot derivatives**: the change in lift and moment when the switch is
  turned on at a state with non-zero alpha-dot, over that alpha-dot.
- **Drag polar**: CD0 + CDK (CL0 + CL_alpha alpha)^2 fitted to the FDM's drag at
  its own trims over ``drag_speeds_fps``, anchored at the design trim. Along the
  trim line the polar absorbs the elevator drag (c172p: 0.06 |de|), which Eq. 2
  lacks, so steady states match over the envelope and not only at one point.
- **Mass and geometry**: mass, Iyy, wing area, chord from the FDM; the thrust
  offset is -M_prop / T at the trim (the propeller's pitching moment per lbf);
  the effective gravity is the one that balances the trim's vertical forces
  (JSBSim's Earth rotates: about 0.11 ft/s^2 below the gravitation at the equator).
- **Engine**: a first-order time constant fitted to the FDM's thrust after a
  throttle step at the held trim airspeed; thrust_max is the full-throttle
  thrust at the trim airspeed. The elevator follows its command within one FDM
  step, so the servo is fast and the rate limit wide (no limiter in the c172p).
- **Normalisation**: Table 2's scales, kept so gains and normalised costs stay
  comparable with the paper (same flight condition, similar aircraft).
"""
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

from ..aircraft import AircraftData, load_aircraft
from ..trim import TrimError, trim_level_flight
from .elevator import ElevatorChain
from .failures import failure_copy
from .fdm import ROOT_DIR, load_fdm, trim_fdm
from .plant import JSBSimPlant
from .properties import PROPERTIES
from .settings import FitSettings, load_jsbsim_data

__all__ = ["FIT_MARK", "FIT_PROPERTIES", "FitResult", "identify", "render_yaml", "trim_comparison"]

#: what the identification reads, beyond the plant's table
FIT_PROPERTIES: dict[str, str] = {
    **PROPERTIES,  # includes the alpha-dot switch and moments/m-aero-lbsft (about the cg)
    "lift": "forces/fwz-aero-lbs",  # wind axes: +z is lift, +x is drag
    "drag": "forces/fwx-aero-lbs",
    "m_prop": "moments/m-prop-lbsft",
    "fbz_aero": "forces/fbz-aero-lbs", "fbz_prop": "forces/fbz-prop-lbs", "fbx_prop": "forces/fbx-prop-lbs",
    "alpha": "aero/alpha-rad", "alphadot": "aero/alphadot-rad_sec",
    "q_aero": "velocities/q-aero-rad_sec", "vt": "velocities/vt-fps",
    "mass": "inertia/mass-slugs", "iyy": "inertia/iyy-slugs_ft2",
    "gravity": "accelerations/gravity-ft_sec2",
}


@dataclass
class FitResult:
    """An identified model: its aircraft data, the JSBSim trim it was fitted at, the settings and diagnostics."""

    aircraft: AircraftData
    jsbsim_trim: dict[str, float]
    settings: FitSettings
    diagnostics: dict = field(default_factory=dict)


def _sample(fdm, chain: ElevatorChain, pitch_trim: float, V: float, theta: float, alpha: float, q: float,
            elevator: float, alphadot_on: float, repeat: int = 1) -> dict[str, float]:
    """Set the state, evaluate the FDM without a time step, return coefficients and inputs."""
    p = FIT_PROPERTIES
    fdm[p["ic_theta"]] = theta
    fdm[p["ic_u"]], fdm[p["ic_w"]], fdm[p["ic_q"]] = V * math.cos(alpha), V * math.sin(alpha), q
    fdm[p["elevator_cmd"]] = chain.norm(elevator) - pitch_trim
    fdm[p["alphadot_switch"]] = alphadot_on
    for _ in range(repeat):  # a second pass makes alpha-dot consistent with this state's accelerations
        fdm.run_ic()
    qS = fdm[p["qbar"]] * fdm[p["area"]]
    c, vt = fdm[p["chord"]], fdm[p["vt"]]
    return {"alpha": fdm[p["alpha"]], "qhat": fdm[p["q_aero"]] * c / (2 * vt), "de": fdm[p["elevator_pos"]],
            "CL": fdm[p["lift"]] / qS, "CD": fdm[p["drag"]] / qS, "Cm": fdm[p["m_aero"]] / (qS * c),
            "CT": fdm[p["thrust"]] / qS, "alphadot": fdm[p["alphadot"]], "ci2vel": c / (2 * vt)}


def _engine_time_constant(fdm, plant: JSBSimPlant, altitude_ft: float, s: FitSettings) -> tuple[float, float]:
    """Eq. 41's time constant fitted twice in series (two equal lags) to the thrust after a throttle step,
    airspeed held (re-initialised each step); and the largest error of that fit, lbf."""
    p = FIT_PROPERTIES
    T0, U = fdm[p["thrust"]], fdm[p["U"]]
    tmap = plant.thrust_map(altitude_ft)
    bias = fdm[p["throttle_cmd"]] - tmap.throttle(T0, U)
    fdm[p["ic_theta"]], fdm[p["ic_u"]], fdm[p["ic_w"]] = fdm[p["theta"]], U, fdm[p["W"]]  # the trim state
    fdm[p["throttle_cmd"]] = tmap.throttle(T0 + s.engine_step_lbf, U) + bias
    n = int(round(s.engine_step_s / s.fdm_dt_s))
    T = np.empty(n)
    for k in range(n):
        fdm.run()
        fdm.run_ic()  # back to the trim state; the engine keeps its rpm and manifold pressure
        T[k] = fdm[p["thrust"]]
    t = np.arange(1, n + 1) * s.fdm_dt_s
    frac = (T - T0) / (T[-1] - T0)

    def two_lags(tau: float) -> np.ndarray:
        return 1.0 - (1.0 + t / tau) * np.exp(-t / tau)

    res = minimize_scalar(lambda tau: float(np.sum((frac - two_lags(tau)) ** 2)), bounds=(0.02, 5.0),
                          method="bounded")
    return float(res.x), float(np.max(np.abs(frac - two_lags(res.x))) * abs(T[-1] - T0))


def _speed_derivative(fdm, plant: JSBSimPlant, altitude_ft: float, du: float) -> float:
    """dT/dU at the trim's throttle, the engine in its steady state at each speed (the FDM's thrust map,
    :class:`~aircraft_models.jsbsim.thrust.ThrustMap`): the thrust change the phugoid, slow beside the
    engine's lag, sees. (At a held rpm the propeller's is about twice as large; JSBSim's FGLinearization
    phugoid agrees with this one, docs/jsbsim.md.)"""
    p = FIT_PROPERTIES
    U = fdm[p["U"]]
    tmap = plant.thrust_map(altitude_ft)
    th = tmap.throttle(fdm[p["thrust"]], U)
    return (tmap.thrust_at(th, U + du) - tmap.thrust_at(th, U - du)) / (2 * du)


@dataclass
class GridPoint:
    """What the identification measured at one trim of the grid."""

    airspeed_fps: float
    altitude_ft: float
    trim: dict[str, float]  # JSBSim's: U, W, theta, alpha, elevator (rad), thrust (lbf), qbar (psf), CD, CL
    rows: list[dict[str, float]]  # the static samples about it (:func:`_sample`)
    thrust_per_fps: float


def _grid_point(fdm, chain: ElevatorChain, plant: JSBSimPlant, V: float, h: float, s: FitSettings) -> GridPoint:
    p = FIT_PROPERTIES
    U1, W1, th1 = fdm[p["U"]], fdm[p["W"]], fdm[p["theta"]]
    de1, pitch_trim = fdm[p["elevator_pos"]], fdm[p["pitch_trim"]]
    alpha1 = math.atan2(W1, U1)
    qS = fdm[p["qbar"]] * fdm[p["area"]]
    trim = {"U": U1, "W": W1, "theta": th1, "alpha": alpha1, "elevator": de1, "thrust": fdm[p["thrust"]],
            "qbar": fdm[p["qbar"]], "CD": fdm[p["drag"]] / qS, "CL": fdm[p["lift"]] / qS,
            "throttle": fdm[p["throttle_cmd"]]}
    dTdU = _speed_derivative(fdm, plant, h, s.speed_step_fps)
    rows = [_sample(fdm, chain, pitch_trim, V, th1, alpha1 + math.radians(a), math.radians(q),
                    de1 + math.radians(e), 0.0)
            for a in s.alpha_offsets_deg for q in s.q_offsets_dps for e in s.elevator_offsets_deg]
    return GridPoint(V, h, trim, rows, dTdU)


def _fit(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least squares: coefficients, their standard errors, residuals."""
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    dof = max(1, len(y) - A.shape[1])
    cov = np.linalg.pinv(A.T @ A) * float(r @ r) / dof
    return coef, np.sqrt(np.clip(np.diag(cov), 0.0, None)), r


def identify(jsbsim_model: str = "c172p", airspeed_fps: float = 168.9, altitude_ft: float = 1000.0,
             settings: FitSettings | None = None, progress=None) -> FitResult:
    """The analytic aircraft data of ``jsbsim_model``, identified over the grid of trims of its JSBSim data
    file's ``identification`` (or ``settings``), anchored at the design condition (``airspeed_fps``,
    ``altitude_ft``); ``progress`` is called with 1 after each grid point."""
    jdata = load_jsbsim_data(jsbsim_model)
    s = settings or jdata.identification
    plant = JSBSimPlant(jsbsim_model)  # validates the model name; supplies the thrust map
    try:
        with tempfile.TemporaryDirectory(prefix=f"jsbsim-fit-{jsbsim_model}-") as tmp:
            aircraft_dir = failure_copy(ROOT_DIR, jsbsim_model, Path(tmp))
            chain = ElevatorChain.from_definition(aircraft_dir / jsbsim_model / f"{jsbsim_model}.xml", jsbsim_model)

            def trimmed(V: float, h: float = altitude_ft):
                f = load_fdm(jsbsim_model, aircraft_dir, s.fdm_dt_s, FIT_PROPERTIES)
                trim_fdm(f, V, h, jsbsim_model)
                return f

            fdm = trimmed(airspeed_fps)
            grid, skipped = [], []
            for h in s.grid_altitudes_ft:
                for V in s.grid_airspeeds_fps:
                    try:
                        grid.append(_grid_point(trimmed(V, h), chain, plant, V, h, s))
                    except TrimError:
                        skipped.append((V, h))  # outside the model's trimmable range (c182: below ~150 ft/s)
                    if progress is not None:
                        progress(1)
            return _identify(fdm, trimmed, chain, plant, jsbsim_model, airspeed_fps, altitude_ft, s, jdata.envelope,
                             grid, skipped)
    finally:
        plant.close()


def _identify(fdm, trimmed, chain, plant, model, V, h, s: FitSettings, envelope, grid: list[GridPoint],
              skipped: list[tuple[float, float]]) -> FitResult:
    p = FIT_PROPERTIES
    if len(grid) < 3:
        raise TrimError(f"identification of {model}: JSBSim trims at only {len(grid)} points of the grid "
                        f"{list(s.grid_airspeeds_fps)} ft/s x {list(s.grid_altitudes_ft)} ft")
    U1, W1, th1 = fdm[p["U"]], fdm[p["W"]], fdm[p["theta"]]
    de1, T1, pitch_trim = fdm[p["elevator_pos"]], fdm[p["thrust"]], fdm[p["pitch_trim"]]
    alpha1 = math.atan2(W1, U1)
    jsb_trim = {"U_fps": U1, "W_fps": W1, "theta_deg": math.degrees(th1), "alpha_deg": math.degrees(alpha1),
                "elevator_deg": math.degrees(de1), "thrust_lbf": T1, "throttle": fdm[p["throttle_cmd"]]}
    m, iyy, S, c = fdm[p["mass"]], fdm[p["iyy"]], fdm[p["area"]], fdm[p["chord"]]
    # effective gravity: what balances the trim's vertical forces (body z), wings level to 0.04 deg
    g_eff = -(fdm[p["fbz_aero"]] + fdm[p["fbz_prop"]]) / (m * math.cos(th1) * math.cos(fdm[p["phi"]]))
    dT = -fdm[p["m_prop"]] / T1  # nose-up propeller moment: thrust line below the cg is a negative offset
    thrust_angle = math.degrees(math.atan2(-fdm[p["fbz_prop"]], fdm[p["fbx_prop"]]))
    tau, tau_err = _engine_time_constant(trimmed(V), plant, h, s)

    # static lift and moment: every sample of every grid point, one least-squares fit each. The moment's
    # elevator power grows with the thrust coefficient (prop wash on the tail): its term is (Cm_de + Cm_de_thrust CT) de
    a_max = math.radians(s.alpha_max_fit_deg)
    kept = [(i, r) for i, g in enumerate(grid) for r in g.rows if r["alpha"] <= a_max]  # Eq. 2's lift is linear
    rows = [r for _, r in kept]  # up to there
    point = np.array([i for i, _ in kept])  # the grid point of each row, for the residuals per point
    one = np.ones(len(rows))
    a_, q_, e_ = (np.array([r[k] for r in rows]) for k in ("alpha", "qhat", "de"))
    ct = np.array([r["CT"] for r in rows])
    (CL0, CLa, CLq, CLde), se_CL, res_CL = _fit(np.column_stack([one, a_, q_, e_]), np.array([r["CL"] for r in rows]))
    (Cm0, Cma, Cma2, Cmq, Cmde, CmdeT), se_Cm, res_Cm = _fit(np.column_stack([one, a_, a_ * a_, q_, e_, e_ * ct]),
                                                             np.array([r["Cm"] for r in rows]))

    # alpha-dot: the switch on minus off at the design trim, at a state whose accelerations give alpha-dot
    def sample(da=0.0, dq=0.0, dde=0.0, on=0.0, repeat=1):
        return _sample(fdm, chain, pitch_trim, V, th1, alpha1 + da, dq, de1 + dde, on, repeat)

    probe = math.radians(s.alphadot_probe_elevator_deg)
    sample(dde=probe, on=1.0)
    on = sample(dde=probe, on=1.0, repeat=2)
    off = sample(dde=probe, on=0.0)
    k = on["alphadot"] * c / (2 * U1)  # Eq. 2 scales alpha-dot by cbar / (2 U1)
    CLad, Cmad = (on["CL"] - off["CL"]) / k, (on["Cm"] - off["Cm"]) / k

    # drag along JSBSim's trim lines (every grid point): the polar absorbs the elevator's drag
    # (c172p: 0.06 |de|), which Eq. 2 lacks, so steady states match over the envelope
    al = np.array([g.trim["alpha"] for g in grid])
    w2 = (CL0 + CLa * al) ** 2
    (CD0, CDa, CDK), se_CD, res_CD = _fit(np.column_stack([np.ones(len(grid)), al, w2]),
                                          np.array([g.trim["CD"] for g in grid]))

    thrust_max = plant.thrust_map(h).max_thrust(U1)
    speeds, alts = sorted({g.airspeed_fps for g in grid}), sorted({g.altitude_ft for g in grid})
    per_fps = [[_nearest(grid, Vi, hi).thrust_per_fps for Vi in speeds] for hi in alts]
    max_lbf = [[plant.thrust_map(hi).max_thrust(Vi) for Vi in speeds] for hi in alts]
    paper = load_aircraft("cessna182")
    data = {
        "name": model,
        "description": f"JSBSim {model}, identified over its trims at {min(speeds):g}-{max(speeds):g} ft/s, "
                       f"{min(alts):g}-{max(alts):g} ft, anchored at {V:g} ft/s, {h:g} ft (harness fit-model)",
        "source": f"harness fit-model --jsbsim-model {model} --airspeed {V:g} --altitude {h:g}",
        "mass": {"weight_lbf": m * g_eff, "g_fps2": g_eff, "iyy_slugft2": iyy},
        "geometry": {"wing_area_ft2": S, "chord_ft": c, "thrust_offset_ft": dT, "thrust_angle_deg": thrust_angle + 0.0},
        "aero": {"CL0": CL0, "CL_alpha": CLa, "CL_alphadot": CLad, "CL_q": CLq, "CL_de": CLde,
                 "Cm0": Cm0, "Cm_alpha": Cma, "Cm_alphadot": Cmad, "Cm_q": Cmq, "Cm_de": Cmde,
                 "CD0": CD0, "CDK": CDK, "CD_alpha": CDa, "Cm_de_thrust": min(CmdeT, 0.0), "Cm_alpha2": Cma2},
        "actuators": {"elevator_rate_limit_dps": s.rate_limit_dps, "elevator_servo_wn_rad_s": s.servo_wn_rad_s,
                      "elevator_servo_zeta": s.servo_zeta,
                      "elevator_min_deg": math.degrees(chain.rad_min), "elevator_max_deg": math.degrees(chain.rad_max),
                      "engine_time_constant_s": tau, "engine_lag_stages": 2,
                      "thrust_min_lbf": 0.0, "thrust_max_lbf": thrust_max},
        "normalisation": paper.normalisation.model_dump(),
        "design_condition": {"airspeed_fps": V, "altitude_ft": h},
        "propulsion": {"airspeeds_fps": speeds, "altitudes_ft": alts, "per_fps": per_fps, "max_lbf": max_lbf},
        "jsbsim_model": model,
        "envelope": envelope.model_dump(),  # the adapter's, for the analytic plant of this model
    }
    names = {"CL": ("CL0", "CL_alpha", "CL_q", "CL_de"),
             "Cm": ("Cm0", "Cm_alpha", "Cm_alpha2", "Cm_q", "Cm_de", "Cm_de_thrust"), "CD": ("CD0", "CD_alpha", "CDK")}
    spread = {n: float(e) for key, se in (("CL", se_CL), ("Cm", se_Cm), ("CD", se_CD)) for n, e in zip(names[key], se)}
    def rms(res: np.ndarray, i: int) -> float:
        mine = res[point == i]
        return float(np.sqrt(np.mean(mine ** 2))) if mine.size else math.nan

    points = [{"airspeed_fps": g.airspeed_fps, "altitude_ft": g.altitude_ft, "thrust_per_fps": g.thrust_per_fps,
               "rms_CL": rms(res_CL, i), "rms_Cm": rms(res_Cm, i),
               "CD_residual": float(res_CD[i])} for i, g in enumerate(grid)]
    diag = {"rms_CL": float(np.sqrt(np.mean(res_CL ** 2))), "rms_Cm": float(np.sqrt(np.mean(res_Cm ** 2))),
            "rms_CD_trim_line": float(np.sqrt(np.mean(res_CD ** 2))), "alphadot_probe_rad_s": on["alphadot"],
            "g_gravitation_fps2": fdm[p["gravity"]], "samples": len(rows), "grid": points, "skipped": skipped,
            "standard_errors": spread, "engine_fit_max_error_lbf": tau_err,
            "grid_airspeeds_fps": list(s.grid_airspeeds_fps), "grid_altitudes_ft": list(s.grid_altitudes_ft)}
    return FitResult(AircraftData.model_validate(data), jsb_trim, s, diag)


def _nearest(grid: list[GridPoint], V: float, h: float) -> GridPoint:
    """The grid point at (V, h), or the nearest that trimmed."""
    return min(grid, key=lambda g: (abs(g.airspeed_fps - V) / 10.0) ** 2 + (abs(g.altitude_ft - h) / 1000.0) ** 2)


# -- output ---------------------------------------------------------------------------------
def _g(v: float) -> str:
    return f"{v:.7g}"


def render_yaml(result: FitResult) -> str:
    """The aircraft data file, in the layout of cessna182.yaml, with where each number comes from."""
    a = result.aircraft
    m, geo, ae, act, n, dc = a.mass, a.geometry, a.aero, a.actuators, a.normalisation, a.design_condition
    t, d = result.jsbsim_trim, result.diagnostics
    se = d["standard_errors"]
    pr = a.propulsion
    grid = "\n".join(f"#   {g['airspeed_fps']:5g} ft/s {g['altitude_ft']:6g} ft: rms residual CL {g['rms_CL']:.1e}, "
                     f"Cm {g['rms_Cm']:.1e}; CD on the trim line {g['CD_residual']:+.1e}" for g in d["grid"])
    skipped = ", ".join(f"{v:g} ft/s {h:g} ft" for v, h in d["skipped"]) or "none"
    g_grav = result.diagnostics["g_gravitation_fps2"]
    travel = f"{-act.elevator_min_deg:.4g} deg up, {act.elevator_max_deg:.4g} down"
    return f"""\
# JSBSim {a.jsbsim_model}, identified from the FDM by `{a.source}`.
# Do not edit by hand: rerun the command. How each number is found: aircraft_models/jsbsim/identify.py, docs/jsbsim.md.
# JSBSim {jsbsim_version()}. Its trim at the design condition: U {t['U_fps']:.4f} ft/s, W {t['W_fps']:.4f} ft/s,
# theta {t['theta_deg']:.4f} deg, elevator {t['elevator_deg']:.4f} deg, thrust {t['thrust_lbf']:.3f} lbf (throttle
# {t['throttle']:.4f}).
# Identified over JSBSim's trims at {d['grid_airspeeds_fps']} ft/s x {d['grid_altitudes_ft']} ft
# ({d['samples']} static samples; points JSBSim could not trim: {skipped}). Residuals per point:
{grid}
name: {a.name}
description: "{a.description}"
source: "{a.source}"
jsbsim_model: {a.jsbsim_model}

mass:
  weight_lbf: {_g(m.weight_lbf)}          # mass (inertia/mass-slugs) times g_fps2
  g_fps2: {_g(m.g_fps2)}              # effective gravity balancing the trim (Earth rotates; gravitation {g_grav:.4f})
  iyy_slugft2: {_g(m.iyy_slugft2)}          # inertia/iyy-slugs_ft2 with the pilot and fuel

geometry:
  wing_area_ft2: {_g(geo.wing_area_ft2)}
  chord_ft: {_g(geo.chord_ft)}
  thrust_offset_ft: {_g(geo.thrust_offset_ft)}    # -M_prop/T: thrust line below the cg pitches nose up
  thrust_angle_deg: {_g(geo.thrust_angle_deg)}

aero:                          # per radian; least squares over the grid (+- standard error)
  CL0: {_g(ae.CL0)}                # +- {se['CL0']:.1e}
  CL_alpha: {_g(ae.CL_alpha)}           # +- {se['CL_alpha']:.1e}
  CL_alphadot: {_g(ae.CL_alphadot)}        # the alpha-dot switch at the design trim
  CL_q: {_g(ae.CL_q)}               # +- {se['CL_q']:.1e}
  CL_de: {_g(ae.CL_de)}              # +- {se['CL_de']:.1e}
  Cm0: {_g(ae.Cm0)}                # +- {se['Cm0']:.1e}
  Cm_alpha: {_g(ae.Cm_alpha)}          # +- {se['Cm_alpha']:.1e}; includes the lift's arm about the cg
  Cm_alpha2: {_g(ae.Cm_alpha2)}          # +- {se['Cm_alpha2']:.1e}; the drag's arm: induced drag grows with alpha^2
  Cm_alphadot: {_g(ae.Cm_alphadot)}
  Cm_q: {_g(ae.Cm_q)}              # +- {se['Cm_q']:.1e}
  Cm_de: {_g(ae.Cm_de)}              # +- {se['Cm_de']:.1e}; without the prop wash...
  Cm_de_thrust: {_g(ae.Cm_de_thrust)}       # +- {se['Cm_de_thrust']:.1e}; ...which adds this times T / (qbar S)
  # drag along JSBSim's trim lines (every grid point): it absorbs the elevator's drag, which Eq. 2 lacks
  CD0: {_g(ae.CD0)}              # +- {se['CD0']:.1e}
  CD_alpha: {_g(ae.CD_alpha)}          # +- {se['CD_alpha']:.1e}
  CDK: {_g(ae.CDK)}              # +- {se['CDK']:.1e}

actuators:
  elevator_rate_limit_dps: {_g(act.elevator_rate_limit_dps)}      # the {a.jsbsim_model} FCS has no rate limit: wide
  elevator_servo_wn_rad_s: {_g(act.elevator_servo_wn_rad_s)}     # nor a servo: fast
  elevator_servo_zeta: {_g(act.elevator_servo_zeta)}
  elevator_min_deg: {_g(act.elevator_min_deg)}         # the FCS travel ({travel})
  elevator_max_deg: {_g(act.elevator_max_deg)}
  engine_time_constant_s: {_g(act.engine_time_constant_s)}     # two equal lags fitted to the FDM's thrust step
  engine_lag_stages: {act.engine_lag_stages}      # (largest error of the fit: {d['engine_fit_max_error_lbf']:.2f} lbf)
  thrust_min_lbf: {_g(act.thrust_min_lbf)}
  thrust_max_lbf: {_g(act.thrust_max_lbf)}         # full throttle at the design condition (propulsion: elsewhere)

# Table 2's scales, as for cessna182 (same flight condition): gains stay comparable.
normalisation:
  U_max_fps: {_g(n.U_max_fps)}
  W_max_fps: {_g(n.W_max_fps)}
  Q_max_dps: {_g(n.Q_max_dps)}
  theta_max_deg: {_g(n.theta_max_deg)}
  elevator_max_deg: {_g(n.elevator_max_deg)}
  thrust_max_lbf: {_g(n.thrust_max_lbf)}

design_condition:
  airspeed_fps: {_g(dc.airspeed_fps)}
  altitude_ft: {_g(dc.altitude_ft)}

# The steady thrust's dT/dU at a held throttle (lbf per ft/s) and the full-throttle thrust (lbf), from the
# FDM's thrust map at every grid point (rows: altitudes; columns: airspeeds).
propulsion:
  airspeeds_fps: {[float(v) for v in pr.airspeeds_fps]}
  altitudes_ft: {[float(v) for v in pr.altitudes_ft]}
  per_fps:
{chr(10).join(f"    - [{', '.join(f'{v:.4f}' for v in row)}]" for row in pr.per_fps)}
  max_lbf:
{chr(10).join(f"    - [{', '.join(f'{v:.2f}' for v in row)}]" for row in pr.max_lbf)}

# The analytic plant's sane envelope (not part of the model: kept out of the content hash).
envelope:
{_block(a.envelope.model_dump())}
"""


def jsbsim_version() -> str:
    """The installed JSBSim's version, recorded in the model file."""
    from .log import jsbsim

    return getattr(jsbsim, "__version__", "unknown")


def _block(values: dict[str, float]) -> str:
    return "\n".join(f"  {k}: {_g(v)}" for k, v in values.items())


def trim_comparison(aircraft: AircraftData, speeds_fps: list[float], altitude_ft: float) -> list[dict[str, float]]:
    """Analytic trim of ``aircraft`` against JSBSim's at each speed (deg, lbf)."""
    plant = JSBSimPlant.for_model(aircraft)
    rows = []
    try:
        for V in speeds_fps:
            try:
                j = plant.trim(V, altitude_ft).as_dict()
            except TrimError:
                continue  # JSBSim cannot trim there: nothing to compare
            try:
                a = trim_level_flight(aircraft, V, altitude_ft).as_dict()
            except TrimError:
                a = {k: math.nan for k in j}
            rows.append({"airspeed_fps": V, "alpha_jsbsim": j["alpha_deg"], "alpha_model": a["alpha_deg"],
                         "elevator_jsbsim": j["elevator_deg"], "elevator_model": a["elevator_deg"],
                         "thrust_jsbsim": j["thrust_lbf"], "thrust_model": a["thrust_lbf"]})
    finally:
        plant.close()
    return rows


#: the mark render_yaml puts on the first line: a file carrying it was written by this command
FIT_MARK = "identified from the FDM by `harness fit-model"
