"""Frequency-domain analysis of a closed loop: stability margins at a loop break point and handling
qualities of the pitch-attitude response, by linearisation (:mod:`harness.analysis.linear`) and by
frequency sweeps in the nonlinear simulation (:mod:`harness.analysis.sweep`); python-control holds the
systems and computes the margins (:mod:`harness.analysis.margins`, :mod:`harness.analysis.handling`)."""
from __future__ import annotations

import copy
import math

import numpy as np

__all__ = ["HANDLING_METRICS", "MARGIN_BREAKS", "MARGIN_METRICS", "analyse_run"]

#: the loops whose margins every run reports: broken at the plant's inputs, the other loop closed
MARGIN_BREAKS = ("elevator", "throttle")
#: metric name -> (break point, field of :class:`~harness.analysis.margins.LoopMargins`)
MARGIN_METRICS = {
    "margin_elevator_gain_db": ("elevator", "gain_margin_db"),
    "margin_elevator_phase_deg": ("elevator", "phase_margin_deg"),
    "margin_elevator_delay_s": ("elevator", "delay_margin_s"),
    "margin_throttle_gain_db": ("throttle", "gain_margin_db"),
    "margin_throttle_phase_deg": ("throttle", "phase_margin_deg"),
}
#: the fields of each break point in ``summary.json`` (``controllers.NAME.margins.BREAK``)
SUMMARY_FIELDS = ("gain_margin_db", "phase_margin_deg", "gain_crossover_rad_s", "phase_crossover_rad_s",
                  "delay_margin_s", "disk_margin_alpha", "disk_gain_margin_db", "disk_phase_margin_deg")


def analyse_run(sc, result, plant_kind: str | None = None, trim=None) -> dict:
    """The frequency-domain analysis of one flown run, as its scenario's ``analysis`` asks.

    The closed loop is linearised (:func:`harness.analysis.linear.linearise_loop`) about the trim, or the
    run's state at ``analysis.at_s``, with the adaptation frozen, and broken at the elevator and the
    throttle (:data:`MARGIN_BREAKS`).

    Parameters
    ----------
    sc : the scenario
    result : the run (:class:`~harness.loop.simulate.RunResult`)
    plant_kind : the plant it flew (default the run's)
    trim : the plant's trim, if known (saves JSBSim a second trim)

    Returns
    -------
    dict
        ``{"metrics": {...}, "margins": {"elevator": {...}, "throttle": {...}}}`` (:data:`MARGIN_METRICS`,
        :data:`SUMMARY_FIELDS`, non-finite values as None in ``margins``); ``{}`` when the scenario asks for
        no margins; ``{"margins_skipped": reason}`` for a run that did not end ok or a controller that
        cannot be linearised (never raises).
    """
    spec = getattr(sc, "analysis", None)
    if spec is None or not spec.margins:
        return {}
    if result.status != "ok":
        return {"margins_skipped": f"the run did not end ok ({result.status})"}
    plant_kind = plant_kind or result.plant
    # about the trim, the analysis depends on the aircraft, the condition, the step and the controller's
    # settings only: every sample of a campaign that disperses commands, failures, offsets or the air shares it
    key = None if spec.at_s is not None else (plant_kind, result.controller, sc.model_dump_json(include=_AT_TRIM))
    if key is not None and key in _AT_TRIM_CACHE:
        return _tree_copy(_AT_TRIM_CACHE[key])
    if key is None:
        return _linearised_analysis(sc, result, plant_kind, spec, trim)
    try:
        # the user cache (aircraft_models.cache) keeps it across processes: a hit needs neither the linearisation
        # nor python-control (about 1.5 s of imports)
        from aircraft_models.cache import cached_json
        analysis = cached_json("analysis-at-trim", _disk_key(sc, result.controller, plant_kind, key[2]),
                               lambda: _linearised_analysis(sc, result, plant_kind, spec, trim, strict=True))
    except _NotLinearisable as exc:
        return {"margins_skipped": str(exc)}
    if len(_AT_TRIM_CACHE) >= 256:
        _AT_TRIM_CACHE.pop(next(iter(_AT_TRIM_CACHE)))
    _AT_TRIM_CACHE[key] = _tree_copy(analysis)
    return analysis


#: what :func:`_tree_copy` keeps as it is: immutable
_ATOMS = (str, int, float, type(None))


def _tree_copy(value):
    """A deep copy of an analysis (dicts and lists of numbers, strings, None: JSON's), each sample's own to change
    (judge_run pops its metrics); a tenth of ``copy.deepcopy``'s time, which it falls back on for anything else."""
    if isinstance(value, dict):
        return {k: _tree_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_tree_copy(v) for v in value]
    return value if isinstance(value, _ATOMS) else copy.deepcopy(value)


class _NotLinearisable(Exception):
    """The analysis could not be made (its message: ``margins_skipped``'s); raised so that it is not cached."""


def _linearised_analysis(sc, result, plant_kind: str, spec, trim, strict: bool = False) -> dict:
    """:func:`analyse_run`'s analysis, computed; ``strict``: a controller that cannot be linearised raises
    :class:`_NotLinearisable` instead of returning ``margins_skipped``."""
    try:
        from harness.analysis.linear import linearise_loop
        from harness.analysis.margins import loop_margins

        cl = linearise_loop(sc, result.controller, plant_kind, at_s=spec.at_s,
                            result=result if spec.at_s is not None else None, trim=trim)
        margins = {b: loop_margins(cl.loop(b)) for b in MARGIN_BREAKS}
    except Exception as exc:  # a controller without a linearisable form: no margins, the run stands
        reason = f"not linearisable: {type(exc).__name__}: {exc}"
        if strict:
            raise _NotLinearisable(reason) from exc
        return {"margins_skipped": reason}
    metrics = {name: float(getattr(margins[b], f)) for name, (b, f) in MARGIN_METRICS.items()}
    out = {b: {f: v for f, v in m.as_dict().items() if f in SUMMARY_FIELDS} for b, m in margins.items()}
    poles = cl.eigenvalues()
    metrics = {k: v for k, v in metrics.items() if not math.isnan(v)}
    analysis = {"metrics": metrics, "margins": out,
                "margins_linearised": {"at_s": spec.at_s, "closed_loop_stable": bool(poles.real.max() < 0),
                                       "largest_pole_real_1_s": float(poles.real.max()),
                                       "gains": [float(g) for g in cl.point.get("gains", ())] or None,
                                       "sample_hold_delay_s": float(cl.hold_delay_s)}}
    if spec.handling_qualities:
        analysis["handling_qualities"], hq_metrics = _handling(cl, trim, sc)
        metrics.update(hq_metrics)
    return analysis


def _disk_key(sc, controller: str, plant_kind: str, settings: str) -> dict:
    """The user cache's key of the analysis about the trim: the scenario's fields it depends on (``settings``,
    :data:`_AT_TRIM`), the controller and plant, the controllers' aircraft data and their SNAC critics' files,
    JSBSim's own key (:meth:`~aircraft_models.jsbsim.plant.JSBSimPlant.disk_key`: version, definition, adapter
    settings), the libraries' versions and the whole project's source (the linearisation reaches into every
    package)."""
    import platform

    import scipy

    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.cache import files_hash, source_hash
    from controllers.snac import search_dirs
    from harness.plants import model_aircraft

    aircraft = load_aircraft(model_aircraft(sc, plant_kind))
    critics = sorted(p for d in search_dirs() if d.is_dir() for p in d.glob(f"snac-{aircraft.name}-*.json"))
    key: dict = {"settings": settings, "controller": controller, "plant": plant_kind,
                 "aircraft": aircraft.content_hash(), "critics": [p.name for p in critics],
                 "critics_hash": files_hash(critics), "python": platform.python_version(), "numpy": np.__version__,
                 "scipy": scipy.__version__, "control": _version("control"),
                 "code": source_hash("aircraft_models", "controllers", "harness")}
    if plant_kind == "jsbsim":
        from aircraft_models.jsbsim.plant import JSBSimPlant

        key["jsbsim"] = JSBSimPlant.model_disk_key(aircraft)
    return key


def _version(dist: str) -> str:
    """An installed distribution's version, without importing it (python-control's import alone is ~1 s)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "absent"


#: metric name -> field of :meth:`harness.analysis.handling.HandlingQualities.as_dict`
HANDLING_METRICS = {"handling_level_nd": "level", "handling_short_period_wn_rad_s": "short_period_wn_rad_s",
                    "handling_short_period_zeta_nd": "short_period_zeta", "handling_cap_nd": "cap",
                    "handling_bandwidth_rad_s": "bandwidth_rad_s", "handling_phase_delay_s": "phase_delay_s"}


def _handling(cl, trim, sc) -> tuple[dict, dict[str, float]]:
    """The handling qualities of the linearised loop's theta/theta_cmd (:func:`harness.analysis.handling.
    handling_qualities`, Category B): summary.json's entry (non-finite values None) and the metrics."""
    import control

    from harness.analysis.handling import handling_qualities

    V = float(trim.airspeed_fps) if trim is not None else float(sc.trim.airspeed_fps)
    try:
        pitch = cl.pitch_response()
        w = np.geomspace(0.05, 20.0, 60)
        gamma_over_theta = control.frd(cl.flight_path_response()(1j * w) / pitch(1j * w), w)  # gamma/theta
        hq = handling_qualities(pitch, V, flight_path=gamma_over_theta).as_dict()
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # no fit: no figures, the run stands
        return {"skipped": f"{type(exc).__name__}: {exc}"}, {}
    entry = {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in hq.items()}
    metrics = {name: float(hq[field]) for name, field in HANDLING_METRICS.items()
               if isinstance(hq.get(field), (int, float)) and math.isfinite(float(hq[field]))}
    return entry, metrics


#: the scenario fields the analysis about the trim depends on (the key of its per-process cache)
_AT_TRIM = {"aircraft", "jsbsim_aircraft", "trim", "dt_s", "gains", "ndi", "adaptation", "snac_ndi", "jsbsim",
            "analysis"}
_AT_TRIM_CACHE: dict[tuple, dict] = {}
