"""Open-loop responses to elevator and throttle doublets: the fitted model against JSBSim, with
difference plots (NESC check-case practice: the reference, the model and their difference per channel).

From each plant's own level trim at a condition, with the other control held (the throttle held, not
the thrust: the propeller's thrust follows the airspeed), the plants fly :data:`DOUBLETS` for
:data:`DURATION_S`. JSBSim is flown bare (controls written, ``fdm.run()``, its full trim's aileron and
rudder kept); the analytic plant (:class:`~aircraft_models.analytic.AnalyticPlant`) is given, each
step, the thrust command that holds its throttle: the trim thrust plus the steady thrust's change with
airspeed (``propulsion.per_fps``) plus, for the throttle doublet, JSBSim's own thrust per unit
throttle at the trim (the analytic model has no throttle of its own; its thrust command is the
throttle's thrust).

Tolerance, per channel: the largest |JSBSim - analytic| over the response within
:data:`DOUBLET_REL` of the channel's largest excursion in JSBSim, plus a floor of the channel's
resolution (:data:`DOUBLET_FLOOR`). Why 15%: the open-loop check admits 5% in the modes' frequencies
and 0.02 in the phugoid's damping; over the 30 s flown (a phugoid period and more) a 5% frequency
error alone moves a lightly damped oscillation by up to 2 sin(pi 0.05 t/T) ~ 15% of its amplitude at
t = T. The floors are below what a pilot or a controller would notice: 0.3 ft/s, 0.05 deg of alpha and
pitch, 0.1 deg/s.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["DOUBLETS", "DOUBLET_FLOOR", "DOUBLET_REL", "DURATION_S", "POINTS", "doublet_case", "doublet_cases",
           "doublets_figure"]

#: the doublets: name -> (which control, size: elevator deg or throttle 0..1, each half's length s, start s)
DOUBLETS: dict[str, tuple[str, float, float, float]] = {
    "elevator": ("elevator", 1.0, 1.0, 1.0),
    "throttle": ("throttle", 0.05, 3.0, 1.0),
}
DURATION_S = 30.0
#: the compared channels and their floors (channel units)
DOUBLET_FLOOR = {"U_fps": 0.3, "alpha_deg": 0.05, "Q_dps": 0.1, "theta_deg": 0.05}
DOUBLET_REL = 0.15
#: where the doublets fly: the design point and the corners of the open-loop grid
POINTS = ((170.0, 1000.0), (130.0, 5000.0), (200.0, 8000.0))
_DT = 0.01


def _input(kind: str, t: float) -> float:
    _, size, half, start = DOUBLETS[kind]
    return size if start <= t < start + half else -size if start + half <= t < start + 2 * half else 0.0


def _jsbsim(model: str, V: float, h: float, kind: str) -> tuple[dict[str, np.ndarray], float]:
    """JSBSim's response (channels over time) and its thrust per unit throttle at the trim (lbf)."""
    from aircraft_models.jsbsim.plant import JSBSimPlant
    from aircraft_models.jsbsim.properties import PROPERTIES as P

    plant = JSBSimPlant(model)
    try:
        fdm = plant.trimmed_fdm(V, h)
        tmap = plant.thrust_map(h)
        chain = plant.chain
        U0, th0 = fdm[P["U"]], fdm[P["throttle_cmd"]]
        k_th = (tmap.thrust_at(th0 + 0.01, U0) - tmap.thrust_at(th0 - 0.01, U0)) / 0.02
        de0, e0, pitch_trim = fdm[P["elevator_pos"]], fdm[P["elevator_cmd"]], fdm[P["pitch_trim"]]
        n_fdm = max(1, int(round(_DT / fdm.get_delta_t())))
        n = int(round(DURATION_S / _DT))
        out = {c: np.empty(n + 1) for c in ("U_fps", "alpha_deg", "Q_dps", "theta_deg")}
        for k in range(n + 1):
            out["U_fps"][k], out["Q_dps"][k] = fdm[P["U"]], math.degrees(fdm[P["Q"]])
            out["alpha_deg"][k] = math.degrees(math.atan2(fdm[P["W"]], fdm[P["U"]]))
            out["theta_deg"][k] = math.degrees(fdm[P["theta"]])
            if k == n:
                break
            u = _input(kind, k * _DT)
            if kind == "elevator":
                fdm[P["elevator_cmd"]] = chain.norm(de0 + math.radians(u)) - pitch_trim
            else:
                fdm[P["elevator_cmd"]] = e0
                fdm[P["throttle_cmd"]] = th0 + u
            for _ in range(n_fdm):
                fdm.run()
    finally:
        plant.close()
    return out, k_th


def _analytic(aircraft, V: float, h: float, kind: str, k_th: float) -> dict[str, np.ndarray]:
    from aircraft_models.analytic import AnalyticPlant
    from aircraft_models.states import Controls

    plant = AnalyticPlant(aircraft)
    trim = plant.trim(V, h)
    obs = plant.reset(trim, trim.state)
    de0, T0, U0 = trim.controls.elevator, trim.controls.thrust, trim.state.U
    T_U = aircraft.propulsion.thrust_per_fps(U0, h) if aircraft.propulsion is not None else 0.0
    n = int(round(DURATION_S / _DT))
    out = {c: np.empty(n + 1) for c in ("U_fps", "alpha_deg", "Q_dps", "theta_deg")}
    for k in range(n + 1):
        s = obs.state
        out["U_fps"][k], out["Q_dps"][k] = s.U, math.degrees(s.Q)
        out["alpha_deg"][k], out["theta_deg"][k] = math.degrees(math.atan2(s.W, s.U)), math.degrees(s.theta)
        if k == n:
            break
        u = _input(kind, k * _DT)
        de = de0 + (math.radians(u) if kind == "elevator" else 0.0)
        # the throttle held (or doubled): its thrust at this airspeed, as the propeller gives it
        T = T0 + T_U * (s.U - U0) + (k_th * u if kind == "throttle" else 0.0)
        res = plant.step(Controls(de, T), _DT)
        if res.terminated:
            raise RuntimeError(f"the analytic plant left its envelope on the {kind} doublet: {res.reason}")
        obs = res.observation
    plant.close()
    return out


def doublet_case(model: str, V: float, h: float, kind: str) -> dict:
    """One doublet at one condition: both plants' responses, per channel the largest difference, when,
    its tolerance and a verdict (module docstring)."""
    from aircraft_models.aircraft import load_aircraft

    aircraft = load_aircraft(model)
    fdm_model = getattr(aircraft, "jsbsim_model", None) or model
    j, k_th = _jsbsim(fdm_model, V, h, kind)
    a = _analytic(aircraft, V, h, kind, k_th)
    t = np.arange(len(j["U_fps"])) * _DT
    rows = []
    for ch, floor in DOUBLET_FLOOR.items():
        d = j[ch] - a[ch]
        excursion = float(np.max(np.abs(j[ch] - j[ch][0])))
        i = int(np.argmax(np.abs(d)))
        tol = DOUBLET_REL * excursion + floor
        rows.append({"channel": ch, "max_abs": float(abs(d[i])), "t_max_s": float(t[i]),
                     "rms": float(np.sqrt(np.mean(d ** 2))), "jsbsim_excursion": excursion, "tolerance": tol,
                     "verdict": "pass" if abs(d[i]) <= tol else "fail"})
    return {"airspeed_fps": V, "altitude_ft": h, "doublet": kind, "input": list(DOUBLETS[kind][1:]),
            "thrust_per_throttle_lbf": k_th, "rows": rows,
            "verdict": "pass" if all(r["verdict"] == "pass" for r in rows) else "fail",
            "series": {"t_s": t, "jsbsim": j, "analytic": a}}


def doublet_cases(model: str, points=POINTS, progress=None) -> list[dict]:
    """:func:`doublet_case` for every doublet at every point; ``progress(1)`` after each."""
    cases = []
    for V, h in points:
        for kind in DOUBLETS:
            cases.append(doublet_case(model, V, h, kind))
            if progress is not None:
                progress(1)
    return cases


def doublets_figure(cases: list[dict], model: str):
    """Per case a column: each channel's two responses (JSBSim dashed) above their difference with its
    tolerance band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    chans = list(DOUBLET_FLOOR)
    units = {"U_fps": "ft/s", "alpha_deg": "deg", "Q_dps": "deg/s", "theta_deg": "deg"}
    height = 1.45 * 2 * len(chans) + 1.0
    fig, axes = plt.subplots(2 * len(chans), len(cases), figsize=(3.1 * len(cases), height), sharex="col",
                             squeeze=False)
    # fixed margins: tight_layout measures every label of every panel (48 for the three points), seconds alone
    fig.subplots_adjust(left=0.045, right=0.995, top=1 - 0.45 / height, bottom=0.75 / height, hspace=0.12,
                        wspace=0.28)
    for col, c in enumerate(cases):
        s = c["series"]
        t = s["t_s"]
        for r, row in enumerate(c["rows"]):
            ch = row["channel"]
            top, bot = axes[2 * r, col], axes[2 * r + 1, col]
            top.plot(t, s["analytic"][ch], color="C0", lw=1.0, label="analytic model")
            top.plot(t, s["jsbsim"][ch], color="C1", lw=1.0, ls="--", label="JSBSim")
            bot.plot(t, s["jsbsim"][ch] - s["analytic"][ch], color="C3" if row["verdict"] == "fail" else "k", lw=0.9)
            for sign in (-1, 1):
                bot.axhline(sign * row["tolerance"], color="grey", lw=0.6, ls=":")
            if col == 0:
                top.set_ylabel(f"{ch}\n[{units[ch]}]", fontsize=7)
                bot.set_ylabel(f"JSBSim -\nanalytic [{units[ch]}]", fontsize=7)
            for ax in (top, bot):
                ax.grid(alpha=0.3)
                ax.tick_params(labelsize=6)
                ax.yaxis.set_major_locator(ticker.MaxNLocator(4))  # few ticks: a tick is objects drawn per panel
                ax.xaxis.set_major_locator(ticker.MaxNLocator(4))
        axes[0, col].set_title(f"{c['doublet']} doublet, {c['airspeed_fps']:g} ft/s, {c['altitude_ft']:g} ft: "
                               f"{c['verdict']}", fontsize=7)
        axes[-1, col].set_xlabel("time [s]", fontsize=7)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    handles.append(plt.Line2D([], [], color="grey", lw=0.6, ls=":"))
    labels.append(f"tolerance: {DOUBLET_REL:.0%} of JSBSim's excursion + floor")
    fig.suptitle(f"open-loop doublets of {model}: the fitted model and JSBSim, and their difference", fontsize=9,
                 y=1 - 0.12 / height)
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7, frameon=False)
    return fig
