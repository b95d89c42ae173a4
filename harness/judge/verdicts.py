"""Acceptance criteria and the verdict of a run.

A :class:`Criterion` is a limit on one metric of :mod:`harness.judge.metrics` (``min`` and/or
``max``), evaluated to ``{value, limit, passed, margin, source, reason}``; the margin is
in the metric's units and positive when the limit is met (how far from failing a run was,
so that campaigns and regressions can sort by it). :data:`DEFAULT_CRITERIA` apply to every
scenario; a scenario's ``criteria:`` sets, tightens, loosens or waives any of them, and the
evaluated entry then says so (``source: scenario``, ``default_limit``, ``loosened``).

Three verdicts (:data:`VERDICTS`): ``pass`` when the run ended ``ok`` and every evaluated criterion
passed; ``fail`` when one failed or the run did not end ``ok``; ``undetermined`` when none failed but
one that had to be judged could not be. A run is never passed without a judgement:

- **no final window** (:data:`FINAL_WINDOW`): the last command, failure or discrete gust leaves less
  than the minimum window before the end, so nothing says whether the run settled, oscillates, sits off
  its command or saturates; the entry gives the duration that would give one;
- **a step watched too briefly**: a settling time NaN whose step was watched for less than its limit
  (``settling_observed_*``: the run ended before the step could have settled within the limit).

A default criterion whose metric the run does not have (no step on that channel) is not evaluated; a
metric that is NaN (a response that never settled, a run that diverged) fails.

Blind spots closed: the limit-cycle detector grades periodic hunting, and beside it the final-window
swings (peak to peak about the trend) bound theta, Q and the elevator command whatever their shape;
the surface on a stop or the thrust at a limit over the final window fails (no control margin);
elevator chatter is measured over the whole run, not only the final window.

Continuous turbulence: a 5 % settling band, an overshoot, a residual oscillation, a swing bound and
reversal counting are calm-air measures (MIL-F-8785C 3.1.11 states its residual-oscillation requirement
"in calm air"; measured in light Dryden turbulence, every controller's gust response holds no 5 % band
and reverses the elevator for most of the run). Those criteria (:data:`CALM_AIR`) are not judged there,
and :data:`TURBULENCE_CRITERIA` take their place: the mean tracking error beyond what the gusts explain
(turbulence is zero-mean; a 3 deg mean offset is not turbulence), and the RMS tracking errors against
the turbulence's own intensity. Loads, alpha, saturation and the corrector's weights are judged in all
air. docs/verdicts.md gives the measurements behind every limit and the labelled truth set they were
checked on. A scenario that sets a criterion itself is judged on it.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

__all__ = ["CALM_AIR", "COMMANDS", "CriteriaSet", "Criterion", "DEFAULT_CRITERIA", "FAIL", "FAILURE_STATE_DEFAULTS",
           "FINAL_WINDOW", "PASS", "STATUS", "TURBULENCE_CRITERIA", "TURBULENCE_NOTE", "UNDETERMINED", "VERDICTS",
           "DISCRETE", "default_criteria", "describe_failure", "failing", "judge", "loosened", "normalised_margin",
           "scenario_criteria", "verdict_of", "verdict_reason"]

#: name of the pseudo-criterion on the run's status, evaluated first
STATUS = "status"
#: the three verdicts: every criterion judged and met; one failed (or the run did not end ``ok``); none
#: failed but one that had to be judged could not be (no final window, a step watched too briefly)
PASS, FAIL, UNDETERMINED = "pass", "fail", "undetermined"
VERDICTS = (PASS, FAIL, UNDETERMINED)


@dataclass(frozen=True)
class Criterion:
    """``min <= metrics[metric] <= max`` (either bound may be None); ``reason`` says why this limit."""

    metric: str
    min: float | None = None
    max: float | None = None
    reason: str = ""

    def limit(self) -> dict[str, float]:
        """The bounds that are set, ``{"min": ..., "max": ...}`` (an empty mapping when waived)."""
        return {k: v for k, v in (("min", self.min), ("max", self.max)) if v is not None}

    def evaluate(self, value: float) -> dict:
        """``{value, limit, passed, margin}`` for one metric value."""
        v = float(value)
        if math.isinf(v) and ((v > 0 and self.max is None and self.min is not None)
                              or (v < 0 and self.min is None and self.max is not None)):
            # beyond every bound on the side it must be (an infinite gain margin): met, by an unbounded margin
            return {"value": None, "limit": self.limit(), "passed": True, "margin": None, "note": "infinite"}
        if not math.isfinite(v):
            return {"value": None, "limit": self.limit(), "passed": False, "margin": None}
        margins = ([v - self.min] if self.min is not None else []) + ([self.max - v] if self.max is not None else [])
        margin = min(margins) if margins else math.inf
        return {"value": v, "limit": self.limit(), "passed": margin >= 0.0,
                "margin": margin if math.isfinite(margin) else None}

    def looser_than(self, other: Criterion) -> bool:
        """Whether this limit accepts a value ``other`` rejects (a bound moved out or removed)."""
        lo = other.min is not None and (self.min is None or self.min < other.min)
        hi = other.max is not None and (self.max is None or self.max > other.max)
        return lo or hi


_LC = ("a sustained oscillation (limit cycle) in the final window; MIL-F-8785C 3.1.11 asks that residual "
       "oscillations in calm air not interfere with the pilot's task")
_MARGINS = ("MIL-F-9490D 3.1.3.6 (Table I), as commonly cited: 6 dB of gain margin and 45 deg of phase margin "
            "in each loop, broken one at a time, at airspeeds from V0min to V0max for loop modes from 0.06 Hz to "
            "the first aeroelastic mode (the table relaxes them to 4.5 dB / 30 deg below 0.06 Hz; the stricter "
            "pair is applied)")
#: Defaults, in the order a failing run reports them (the first failing one is shown in tables).
DEFAULT_CRITERIA: tuple[Criterion, ...] = (
    Criterion("limit_cycle_theta_pp_deg", max=0.1, reason=f"{_LC}; 0.1 deg peak to peak of pitch attitude is "
              "engineering judgement (NDI's Fig. 7 limit cycle is 0.17 deg)"),
    Criterion("limit_cycle_elevator_cmd_pp_deg", max=0.5, reason=f"{_LC}; 0.5 deg of elevator command peak to "
              "peak is engineering judgement (a surface hunting behind its rate limiter)"),
    Criterion("limit_cycle_Q_pp_dps", max=0.5, reason=f"{_LC}; 0.5 deg/s peak to peak is engineering judgement "
              "(a 0.1 deg pitch oscillation at a 1.3 s period)"),
    Criterion("limit_cycle_U_pp_fps", max=0.5, reason=f"{_LC}; 0.5 ft/s (0.3 kt) peak to peak is engineering "
              "judgement"),
    Criterion("limit_cycle_nz_pp_g", max=0.04, reason="MIL-F-8785C 3.1.11: sustained residual oscillations of "
              "normal acceleration above 0.02 g (here peak to peak 0.04 g, at the centre of gravity) are excessive"),
    Criterion("steady_state_error_theta_deg", max=0.1, reason="engineering judgement: a noise-free model-based "
              "tracker should hold its pitch command within 0.1 deg over the final window"),
    Criterion("steady_state_error_U_fps", max=1.0, reason="engineering judgement: airspeed held within 1 ft/s "
              "(0.6 kt) of the command over the final window"),
    Criterion("settling_time_theta_s", max=30.0, reason="engineering judgement: the paper's own gains (ktheta 2) "
              "settle its pitch steps in 10-25 s; 30 s fails a response that settles only by drifting or never"),
    Criterion("settling_time_U_s", max=30.0, reason="engineering judgement: the paper's own gains (ku 0.2, a 5 s "
              "time constant) settle its speed steps and regulations in 15-25 s"),
    Criterion("overshoot_theta_pct", max=30.0, reason="MIL-F-8785C 3.2.2.1.2: short-period damping ratio at least "
              "0.35 for Level 1 (Categories A, C); a second-order step with zeta 0.35 overshoots 31%"),
    Criterion("overshoot_U_pct", max=30.0, reason="engineering judgement: the same bound as pitch"),
    Criterion("max_load_factor_g", max=3.8, reason="14 CFR 23.337: positive limit load factor of a normal-category "
              "aeroplane"),
    Criterion("min_load_factor_g", min=-1.52, reason="14 CFR 23.337: negative limit load factor, 0.4 of the "
              "positive one"),
    Criterion("peak_alpha_excursion_deg", max=10.0, reason="engineering judgement: stay well clear of the stall "
              "(about 15 deg angle of attack for a light aeroplane's wing)"),
    Criterion("elevator_position_limited_fraction", max=0.1, reason="engineering judgement: a surface on its stop "
              "more than a tenth of the run has no control margin left"),
    Criterion("final_swing_theta_deg", max=0.5, reason="no blind spot behind the limit-cycle detector: any swing "
              "of pitch attitude over the final window, periodic or not, about its trend line; 0.5 deg is five "
              "times the limit-cycle limit, about the smallest change an attitude indicator shows (engineering "
              "judgement; the shipped calm-air runs that settle show at most 0.2, docs/verdicts.md)"),
    Criterion("final_swing_Q_dps", max=2.0, reason="the same for pitch rate: 2 deg/s peak to peak is a 0.5 deg "
              "swing at a 1.5 s period (the short period's), engineering judgement"),
    Criterion("final_swing_elevator_cmd_deg", max=2.0, reason="the same for the elevator command: 2 deg peak to "
              "peak is a tenth of the c182's travel spent hunting after the response has settled (engineering "
              "judgement)"),
    Criterion("elevator_chatter_s", max=5.0, reason="surface chatter over the whole run: the elevator command "
              "(averaged over 0.1 s) reversing by more than 0.1 deg within 0.5 s of its last reversal (above "
              "1 Hz, faster than the short period) hunts rather than flies the aircraft; a few such cycles "
              "after a failure or a command are a transient, more than 5 s of them is not (engineering "
              "judgement; measured: sensor noise under 0.5 s, the sensed SNAC-NDI's gain hunt up to 13 s, "
              "docs/verdicts.md)"),
    Criterion("elevator_limited_final_fraction", max=0.1, reason="no control margin left: the surface on a stop "
              "over more than a tenth of the final window (its rate limiter is not counted: in severe turbulence "
              "every shipped controller rides it most of the time, and a rate-limited hunt is caught by the "
              "swings and the chatter)"),
    Criterion("thrust_limited_final_fraction", max=0.1, reason="no control margin left: the thrust command at "
              "zero or the engine's ceiling over more than a tenth of the final window (a controller that "
              "holds its command only at full throttle has nothing left for the next gust or command)"),
    Criterion("abc_weights_bounded_bool", min=1.0, reason="sigma-modification (Eq. 38) exists to keep the bias "
              "weights bounded: no larger in the last quarter of the run than before it"),
    *(Criterion(f"margin_{loop}_{kind}", min=limit, reason=f"{_MARGINS}; {what} of the {loop} loop broken at the "
                f"{'elevator' if loop == 'elevator' else 'throttle'} command, the other loop closed, the "
                "adaptation frozen (harness.analysis)")
      for loop in ("elevator", "throttle")
      for kind, limit, what in (("gain_db", 6.0, "gain margin, dB"), ("phase_deg", 45.0, "phase margin, deg"))),
    Criterion("handling_level_nd", max=1.0, reason="Level 1 flying qualities of the pitch-attitude response "
              "(when the scenario asks for them, analysis.handling_qualities): the worst of the short-period "
              "damping (MIL-F-8785C 3.2.2.1.2, Category B), CAP (3.2.2.1.1) and the attitude bandwidth and phase "
              "delay (MIL-STD-1797A 4.2.1.2, Category C's boundaries) of a lower-order equivalent-system fit"),
)

#: After a failure MIL-F-8785C 3.1.10 accepts Level 2 flying qualities: short-period damping 0.25
#: (Categories A, C), a 44% overshoot. Applied by default to a scenario that has failures.
FAILURE_STATE_DEFAULTS: tuple[Criterion, ...] = (
    Criterion("overshoot_theta_pct", max=44.0, reason="MIL-F-8785C 3.1.10, 3.2.2.1.2: after a failure Level 2 "
              "applies, short-period damping at least 0.25; a second-order step with zeta 0.25 overshoots 44%"),
)


def default_criteria(has_failures: bool = False) -> dict[str, Criterion]:
    """The defaults for a scenario, by metric name, in reporting order."""
    out = {c.metric: c for c in DEFAULT_CRITERIA}
    if has_failures:
        out.update({c.metric: c for c in FAILURE_STATE_DEFAULTS})
    return out


@dataclass(frozen=True)
class CriteriaSet:
    """The criteria in force for a scenario: by metric name in reporting order, which of them the
    scenario set, and the defaults those replaced."""

    criteria: dict[str, Criterion]
    from_scenario: frozenset[str] = frozenset()
    replaced: Mapping[str, Criterion] = field(default_factory=dict)
    not_judged: Mapping[str, str] = field(default_factory=dict)  # default name -> why it is not judged here


#: calm-air metrics (prefixes) that continuous turbulence leaves undefined (module docstring)
CALM_AIR = ("settling_time_", "overshoot_", "rise_time_", "steady_state_error_", "limit_cycle_", "final_swing_",
            "elevator_chatter_")
#: what takes their place in continuous turbulence (module docstring; measured in docs/verdicts.md)
TURBULENCE_CRITERIA: tuple[Criterion, ...] = (
    Criterion("tracking_offset_theta_deg", max=0.1, reason="turbulence is zero-mean: the final window's mean "
              "pitch error beyond three standard errors of its own batch means (what the gusts can explain) "
              "is held to the calm-air steady-state limit, 0.1 deg"),
    Criterion("tracking_offset_U_fps", max=1.0, reason="the same for airspeed (air-relative), held to the calm-air "
              "1 ft/s: an airspeed lost to a failure is not turbulence"),
    Criterion("gust_rms_theta_ratio_nd", max=0.25, reason="the final window's RMS pitch error over the gust's own "
              "angle of attack, sigma_w / V: a pitch-attitude hold lets through at most a quarter of it. Measured "
              "(benchmarks/verdict_limits.py: light to severe, five seeds each): the shipped controllers at "
              "most 0.12 holding trim and 0.18 flying the nominal campaign's doublets; the aircraft with its "
              "controls held at trim 2.0-2.1 (docs/verdicts.md)"),
    Criterion("gust_rms_U_ratio_nd", max=2.0, reason="the final window's RMS airspeed error over sigma_u: a 10 s "
              "window of a gust with a 6 s time scale holds few of its cycles, so the bound is loose: measured, "
              "the shipped controllers at most 1.62, the aircraft with its controls held at trim 2.26-2.35 "
              "(docs/verdicts.md)"),
)
TURBULENCE_NOTE = ("not judged: continuous turbulence (a settling band, an overshoot, a final-window mean and a "
                   "residual oscillation are calm-air measures; the response moves with the gusts to the end "
                   "of the run)")


def scenario_criteria(overrides: Mapping[str, object] | None = None, has_failures: bool = False,
                      continuous_turbulence: bool = False) -> CriteriaSet:
    """The defaults with a scenario's ``criteria:`` applied. ``overrides`` maps a metric name to an
    object with ``min``, ``max`` and ``reason``; one with neither bound waives that criterion.
    ``continuous_turbulence``: the default calm-air criteria are not judged (module docstring)."""
    defaults = default_criteria(has_failures)
    criteria, replaced = dict(defaults), {}
    for name, spec in (overrides or {}).items():
        c = Criterion(name, getattr(spec, "min", None), getattr(spec, "max", None), getattr(spec, "reason", ""))
        if name in defaults:
            replaced[name] = defaults[name]
        criteria[name] = c
    mine = frozenset(overrides or ())
    skip = {n: TURBULENCE_NOTE for n in criteria if continuous_turbulence and n.startswith(CALM_AIR)
            and n not in mine}
    if continuous_turbulence:
        criteria = {**criteria, **{c.metric: c for c in TURBULENCE_CRITERIA if c.metric not in mine}}
    return CriteriaSet(criteria, mine, replaced, skip)


def judge(status: str, metrics: Mapping[str, float], cs: CriteriaSet,
          notices: Sequence[str] | None = None) -> tuple[dict[str, dict], str]:
    """Evaluate the criteria of ``cs`` on one run: (name -> entry, verdict). The first entry is the
    run's status (``ok`` required). A default whose metric the run lacks is left out; one the
    scenario set appears with ``passed: None`` (not measured)."""
    out: dict[str, dict] = {STATUS: {"value": status, "limit": "ok", "passed": status == "ok", "margin": None,
                                     "source": "default", "reason": "a run that diverged or failed fails"}}
    for name, c in cs.criteria.items():
        mine = name in cs.from_scenario
        if c.min is None and c.max is None:
            entry = {"value": _finite(metrics.get(name)), "limit": {}, "passed": None, "margin": None,
                     "note": "waived by the scenario"}
        elif name not in metrics:
            if not mine:
                continue
            entry = {"value": None, "limit": c.limit(), "passed": None, "margin": None,
                     "note": "not measured on this run"}
        elif name in cs.not_judged:
            entry = {"value": _finite(metrics[name]), "limit": c.limit(), "passed": None, "margin": None,
                     "note": cs.not_judged[name]}
        else:
            entry = c.evaluate(metrics[name])
            if entry["passed"] is False and entry["value"] is None and name.startswith("settling_time_"):
                observed = metrics.get(name.replace("settling_time_", "settling_observed_", 1))
                if observed is not None and c.max is not None and observed < c.max:
                    entry.update(passed=None, observed_s=observed, undetermined=True,
                                 note=f"undetermined: the run ended {observed:.3g} s after the step, before "
                                      f"the {c.max:g} s limit, without the response settling")
        entry["source"] = "scenario" if mine else "default"
        entry["reason"] = c.reason
        if name in cs.replaced:
            entry["default_limit"] = cs.replaced[name].limit()
            entry["loosened"] = c.looser_than(cs.replaced[name])
        out[name] = entry
    if status == "ok" and "final_window_start_s" not in metrics and "duration_for_final_window_s" in metrics:
        need = metrics["duration_for_final_window_s"]
        out[FINAL_WINDOW] = {"value": None, "limit": {}, "passed": None, "margin": None, "source": "default",
                             "undetermined": True, "duration_for_final_window_s": need,
                             "reason": "the final-window criteria (oscillation, tracking, saturation) need a "
                                       "settled final window",
                             "note": f"undetermined: no final window (the last command, failure or gust leaves "
                                     f"too little of the run); a duration of {need:g} s gives one"}
    if notices:
        out[COMMANDS] = {"value": None, "limit": {}, "passed": None, "margin": None, "source": "default",
                         "notice": True, "note": "; ".join(notices),
                         "reason": "a command the aircraft cannot hold is reported, not judged: the criteria "
                                   "judge how the run flew it"}
    return out, verdict_of(out)


#: name of the pseudo-criterion that says a run had no final window to judge
FINAL_WINDOW = "final_window"
#: name of the entry that reports commands without a steady state (:func:`harness.run.infeasible_commands`)
COMMANDS = "commands"


def verdict_of(criteria: Mapping[str, dict]) -> str:
    """``fail`` if an evaluated criterion failed, else ``undetermined`` if one that had to be judged
    could not be (``undetermined: True``), else ``pass``."""
    if any(e.get("passed") is False for e in criteria.values()):
        return FAIL
    return UNDETERMINED if any(e.get("undetermined") for e in criteria.values()) else PASS


def verdict_reason(criteria: Mapping[str, dict]) -> str:
    """Why a run's verdict is what it is, in one line: the undetermined entries' notes, or the first
    failing criterion; empty for a pass."""
    bad = failing(criteria)
    notices = [f"{k}: {e['note']}" for k, e in criteria.items() if e.get("notice") and e.get("note")]
    if bad:
        return "; ".join([describe_failure(bad[0], criteria[bad[0]]), *notices])
    return "; ".join([f"{k}: {e['note'].removeprefix('undetermined: ')}" for k, e in criteria.items()
                      if e.get("undetermined") and e.get("note")] + notices)


def _finite(v) -> float | None:
    return float(v) if v is not None and math.isfinite(float(v)) else None


#: criteria whose metric takes a few discrete values (a flag, a flying-qualities level): a margin of 0 there is
#: "met", not "on the edge", so they have no normalised margin (:func:`normalised_margin`)
DISCRETE = ("abc_weights_bounded_bool", "handling_level_nd")


def normalised_margin(name: str, entry: Mapping) -> float | None:
    """The margin of an evaluated criterion divided by the size of the bound it is nearest to, so that margins
    compare across criteria and units (0.5 of its limit left, or 0.2 of it beyond); a bound of 0 divides by 1
    in the metric's unit. None where there is no continuous margin: waived, not judged, undefined (a NaN
    metric), unbounded (an infinite gain margin) or a :data:`DISCRETE` metric."""
    margin, value, lim = entry.get("margin"), entry.get("value"), entry.get("limit")
    if name in DISCRETE or margin is None or value is None or not isinstance(lim, Mapping) or not lim:
        return None
    lo, hi = lim.get("min"), lim.get("max")  # the nearer bound, the lower on a tie (asked for every criterion of
    # every run of a campaign: no list of sides)
    bound = lo if hi is None or lo is not None and (value - lo, lo) <= (hi - value, hi) else hi
    return float(margin) / (abs(float(bound)) or 1.0)


def failing(criteria: Mapping[str, dict]) -> list[str]:
    """Names of the criteria that failed, in reporting order."""
    return [k for k, e in criteria.items() if e.get("passed") is False]


def describe_failure(name: str, entry: Mapping) -> str:
    """One short phrase: ``limit_cycle_theta_pp_deg 0.173 > 0.1``."""
    if name == STATUS:
        return f"status {entry['value']}"
    v, lim = entry.get("value"), entry.get("limit") or {}
    if v is None:
        return f"{name} undefined (never settled or reached)"
    if "max" in lim and v > lim["max"]:
        return f"{name} {v:.3g} > {lim['max']:g}"
    if "min" in lim and v < lim["min"]:
        return f"{name} {v:.3g} < {lim['min']:g}"
    return name


def loosened(*criteria: Mapping[str, dict]) -> list[str]:
    """Phrases for every criterion the scenario loosened or waived, over one or more runs' evaluated
    criteria, each once (for reports)."""
    out: list[str] = []
    for name, e in ((k, v) for c in criteria for k, v in c.items()):
        if e.get("loosened") or e.get("note") == "waived by the scenario":
            lim = e.get("limit") or {}
            new = " and ".join(f"{k} {v:g}" for k, v in lim.items()) or "waived"
            old = " and ".join(f"{k} {v:g}" for k, v in (e.get("default_limit") or {}).items())
            note = f"{name}: {new} (default {old or 'none'})" + (f": {e['reason']}" if e.get("reason") else "")
            if note not in out:
                out.append(note)
    return out
