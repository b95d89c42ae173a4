"""Frequency sweeps in the nonlinear simulation, the flight-test way: a small excitation injected at a
loop break point (or added to the pitch command), the broken-loop or closed-loop frequency response
estimated from the recorded signals, with its coherence.

Break points (:data:`BREAK_POINTS`), each in the harness's internal units:

- at the plant input, ``"elevator"`` (rad) and ``"throttle"`` (lbf): the injection d(t) is added to the
  controller's command before the plant, so the plant receives ``e = u_c + d``;
- at an output, ``"theta"`` (rad) and ``"U"`` (ft/s): d(t) is added to what the controller senses,
  ``e = y + d``, and the plant returns ``y``.

:class:`InjectedController` does this around any :class:`~controllers.base.Controller`. At a plant input,
around a controller with a compiled form, :func:`harness.loop.simulate.simulate` flies it in the compiled loop
of either plant, the injection in its step (the same numbers as the Python loop's, to the bit:
tests/test_sweep.py); at an output, in the Python loop.

The broken-loop response is the two-signal estimate (negative feedback, so ``L = 1`` is the critical
point ``-1`` of the Nyquist plot):

.. math::

    L(j\\omega) = -\\frac{\\hat G_{d \\to r}(j\\omega)}{\\hat G_{d \\to e}(j\\omega)}, \\qquad
    \\hat G_{d \\to x} = \\frac{S_{dx}}{S_{dd}} \\;\\text{(H1)},

with ``r`` the returned signal (``u_c`` at the input, ``y`` at an output) and ``e`` what enters the
broken element; cross and auto spectra from :func:`scipy.signal.csd` and :func:`scipy.signal.welch`,
and the coherence (:func:`scipy.signal.coherence`) the lower of d->e and d->r at each frequency.

Excitations: a Schroeder-phased (crest-factor-minimised) periodic :class:`Multisine` (the default: an
integer number of periods on the DFT grid, so rectangular Welch segments one period long leave no
leakage and the estimate is exact in periodic steady state) or a logarithmic :class:`Chirp`; both faded
in and out.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import control
import numpy as np
from scipy import signal as sps

from aircraft_models.aircraft import load_aircraft
from aircraft_models.states import Controls, LongitudinalState, Observation
from controllers import registry
from controllers.base import Controller, Reference
from harness.loop.simulate import ReferenceSchedule, RunResult, simulate
from harness.loop.step import INJECTION_INPUTS
from harness.plants import model_aircraft
from harness.run import controller_model, controller_settings, initial_state, make_plant, scenario_layer, trim_plant
from harness.scenario import Scenario

__all__ = ["BREAK_POINTS", "Chirp", "DEFAULT_AMPLITUDE", "FrequencyResponse", "GainAtBreak", "InjectedController",
           "LoopSweep", "Multisine", "PitchSweep", "SampledSignal", "SweepError", "SweptReference", "fly_with_gain",
           "h1_response", "sweep_loop", "sweep_pitch_response", "two_signal_response", "without_drift"]

#: loop break points: at the plant input (the controller's command) or at an output (what it senses)
BREAK_POINTS = ("elevator", "throttle", "theta", "U")
#: the default peak injection at each break point, internal units: 0.5 deg elevator, 5 lbf of thrust
#: (about 2% of the cruise trim), 0.5 deg of sensed pitch, 1 ft/s of sensed airspeed; and of the pitch
#: command (``"theta_cmd"``, 0.5 deg)
DEFAULT_AMPLITUDE = {"elevator": math.radians(0.5), "throttle": 5.0, "theta": math.radians(0.5), "U": 1.0,
                     "theta_cmd": math.radians(0.5)}


class SweepError(RuntimeError):
    """A sweep whose run did not end ``ok`` (it diverged or failed): no frequency response."""


@dataclass(frozen=True)
class FrequencyResponse:
    """A frequency response estimated from a sweep: complex values at ``omega_rad_s`` with their
    magnitude-squared coherence (0-1)."""

    omega_rad_s: np.ndarray
    response: np.ndarray
    coherence: np.ndarray

    def to_frd(self, smooth: bool = False) -> control.FrequencyResponseData:
        """The response as python-control's :class:`~control.FrequencyResponseData`."""
        return control.FrequencyResponseData(np.asarray(self.response, dtype=complex),
                                             np.asarray(self.omega_rad_s, dtype=float), smooth=smooth)

    def where(self, keep: np.ndarray) -> FrequencyResponse:
        """The points where the boolean mask ``keep`` holds."""
        return FrequencyResponse(self.omega_rad_s[keep], self.response[keep], self.coherence[keep])

    def coherent(self, min_coherence: float = 0.6) -> FrequencyResponse:
        """The points whose coherence is at least ``min_coherence`` (the usual flight-test floor is 0.6)."""
        return self.where(self.coherence >= min_coherence)

    def band(self, omega_min: float, omega_max: float) -> FrequencyResponse:
        """The points with ``omega_min <= omega <= omega_max`` (rad/s)."""
        return self.where((self.omega_rad_s >= omega_min) & (self.omega_rad_s <= omega_max))

    @property
    def magnitude_db(self) -> np.ndarray:
        """The gain, dB."""
        return 20.0 * np.log10(np.abs(self.response))

    @property
    def phase_deg(self) -> np.ndarray:
        """Phase, deg, unwrapped from the lowest frequency."""
        return np.degrees(np.unwrap(np.angle(self.response)))


# --------------------------------------------------------------------------------------------- excitations

def _fade(t: np.ndarray, t_on: float, t_off: float, fade_s: float) -> np.ndarray:
    """1 between ``t_on + fade_s`` and ``t_off - fade_s``, raised-cosine ramps either side, 0 outside."""
    w = np.zeros_like(t)
    inside = (t >= t_on) & (t <= t_off)
    w[inside] = 1.0
    if fade_s > 0:
        up = inside & (t < t_on + fade_s)
        w[up] = 0.5 * (1 - np.cos(math.pi * (t[up] - t_on) / fade_s))
        down = inside & (t > t_off - fade_s)
        w[down] = 0.5 * (1 - np.cos(math.pi * (t_off - t[down]) / fade_s))
    return w


@dataclass(frozen=True)
class Multisine:
    """A Schroeder-phased periodic multisine of peak ``amplitude``.

    Its period is ``T = 2 pi / omega_min_rad_s`` rounded to the step, its lines up to ``n_lines``
    harmonics of ``2 pi / T`` spaced logarithmically over ``[omega_min, omega_max]``, equal amplitudes,
    Schroeder phases improved by clipping (:meth:`phases`: crest factors 1.5-2.2). It is faded in over ``fade_s``
    within the first ``settle_s`` (discarded: the transient; any stretch of one period of a periodic signal
    is a whole period, so the analysis needs no alignment with t = 0), holds for ``periods`` analysed
    periods, then fades out over ``fade_s``. Duration ``settle_s + periods T + fade_s``.
    """

    omega_min_rad_s: float = 0.25
    omega_max_rad_s: float = 10.0
    amplitude: float = 1.0
    n_lines: int = 60
    periods: int = 3
    settle_s: float = 30.0
    fade_s: float = 5.0
    crest_iterations: int = 200

    def _settle_samples(self, dt: float) -> int:
        return int(round(max(self.settle_s, self.fade_s) / dt))

    def period_samples(self, dt: float) -> int:
        """Samples of one period of the multisine at step ``dt``."""
        return int(round(2 * math.pi / self.omega_min_rad_s / dt))

    def harmonics(self, dt: float) -> np.ndarray:
        """The excited harmonics of the base frequency ``2 pi / (N_p dt)``."""
        n_p = self.period_samples(dt)
        w0 = 2 * math.pi / (n_p * dt)
        k_lo = max(1, int(round(self.omega_min_rad_s / w0)))
        k_hi = int(math.floor(self.omega_max_rad_s / w0 + 1e-9))
        k_hi = min(k_hi, n_p // 2 - 1)  # below Nyquist
        return np.unique(np.round(np.geomspace(k_lo, k_hi, self.n_lines)).astype(int))

    def phases(self, dt: float) -> np.ndarray:
        """The lines' phases: Schroeder's, ``-pi i (i - 1) / N``, then (the lines being log-spaced, not
        consecutive harmonics, for which Schroeder's alone leaves a crest factor over 3) ``crest_iterations``
        of clipping at 85% of the peak and restoring the lines' amplitudes (Van der Ouderaa, Schoukens and
        Renneboog, IEEE Trans. Instrum. Meas. 37(2), 1988), keeping the lowest crest factor met."""
        n_p = self.period_samples(dt)
        k = self.harmonics(dt)
        i = np.arange(1, len(k) + 1)
        phi = -math.pi * i * (i - 1) / len(k)
        best, best_crest = phi, math.inf
        for _ in range(self.crest_iterations + 1):
            X = np.zeros(n_p // 2 + 1, complex)
            X[k] = np.exp(1j * phi)
            x = np.fft.irfft(X, n_p)
            crest = float(np.max(np.abs(x)) / np.sqrt(np.mean(x * x)))
            if crest < best_crest:
                best, best_crest = phi, crest
            c = 0.85 * np.max(np.abs(x))
            phi = np.angle(np.fft.rfft(np.clip(x, -c, c))[k])
        return best

    def duration_s(self, dt: float) -> float:
        """The multisine's length: settling, the analysed periods and the fade-out, s."""
        return self._settle_samples(dt) * dt + self.periods * self.period_samples(dt) * dt + self.fade_s

    def samples(self, dt: float) -> np.ndarray:
        """The signal at ``k dt``, k = 0 .. duration/dt."""
        n_p = self.period_samples(dt)
        n = int(round(self.duration_s(dt) / dt))
        t = np.arange(n + 1) * dt
        k = self.harmonics(dt)
        phi = self.phases(dt)
        w = 2 * math.pi * k / (n_p * dt)
        one = np.cos(np.outer(np.arange(n_p) * dt, w) + phi).sum(axis=1)
        periodic = np.cos(np.outer(t, w) + phi).sum(axis=1) / np.max(np.abs(one))
        t_end = (self._settle_samples(dt) + self.periods * n_p) * dt
        return self.amplitude * periodic * _fade(t, 0.0, t_end + self.fade_s, self.fade_s)

    def analysis(self, dt: float) -> tuple[slice, dict, np.ndarray]:
        """The samples to analyse, the Welch settings (one rectangular segment per period, no overlap) and
        the excited frequencies' indices in Welch's frequency grid."""
        n_p = self.period_samples(dt)
        start = self._settle_samples(dt)
        return (slice(start, start + self.periods * n_p), dict(nperseg=n_p, noverlap=0, window="boxcar"),
                self.harmonics(dt))


@dataclass(frozen=True)
class Chirp:
    """A logarithmic chirp of peak ``amplitude`` from ``omega_min`` to ``omega_max`` rad/s over
    ``sweep_s``, faded in and out over ``fade_s`` (inside the sweep), then ``tail_s`` of silence.

    The instantaneous frequency is ``omega(t) = omega_min r^(t / sweep_s)``, ``r = omega_max / omega_min``.
    It is analysed by Welch averaging with Hann segments of ``segment_s`` (75% overlap), at the Welch
    frequencies inside the swept band: a coarser frequency grid than the multisine's and, below about
    ``4 pi / segment_s``, biased by the window.
    """

    omega_min_rad_s: float = 0.25
    omega_max_rad_s: float = 10.0
    amplitude: float = 1.0
    sweep_s: float = 100.0
    fade_s: float = 3.0
    tail_s: float = 5.0
    segment_s: float = 50.0

    def duration_s(self, dt: float) -> float:
        """The chirp's length with its fades, s."""
        return self.sweep_s + self.tail_s

    def samples(self, dt: float) -> np.ndarray:
        """The injection, one value per step of ``dt``."""
        n = int(round(self.duration_s(dt) / dt))
        t = np.arange(n + 1) * dt
        lr = math.log(self.omega_max_rad_s / self.omega_min_rad_s)
        phase = self.omega_min_rad_s * self.sweep_s / lr * (np.exp(lr * np.minimum(t, self.sweep_s) / self.sweep_s)
                                                            - 1)
        return self.amplitude * np.sin(phase) * _fade(t, 0.0, self.sweep_s, self.fade_s)

    def analysis(self, dt: float) -> tuple[slice, dict, np.ndarray]:
        """(the samples analysed, the estimator's Welch settings, the frequencies reported)."""
        nper = int(round(self.segment_s / dt))
        n = int(round(self.duration_s(dt) / dt)) + 1
        nper = min(nper, n)
        w = 2 * math.pi * np.fft.rfftfreq(nper, dt)
        lines = np.flatnonzero((w >= self.omega_min_rad_s) & (w <= self.omega_max_rad_s) & (w >= 4 * w[1]))
        return slice(0, n), dict(nperseg=nper, noverlap=3 * nper // 4, window="hann"), lines


Excitation = Multisine | Chirp


@dataclass(frozen=True)
class SampledSignal:
    """An excitation tabulated on the control steps: ``values[k]`` at ``t = k dt``, 0 outside."""

    dt: float
    values: np.ndarray

    def __call__(self, t: float) -> float:
        k = int(round(t / self.dt))
        return float(self.values[k]) if 0 <= k < len(self.values) else 0.0


# --------------------------------------------------------------------------------------------- estimation

def h1_response(d: np.ndarray, y: np.ndarray, dt: float, excitation: Excitation) -> FrequencyResponse:
    """The H1 estimate ``S_dy / S_dd`` of the response of ``y`` to the injection ``d`` (both sampled at
    ``dt``) at the excitation's frequencies, with the coherence of d and y."""
    sl, kw, lines = excitation.analysis(dt)
    d, y = np.asarray(d, float)[sl], np.asarray(y, float)[sl]
    if isinstance(excitation, Multisine):
        y = without_drift(y, kw["nperseg"])
    fs = 1.0 / dt
    f, s_dd = sps.welch(d, fs, **kw)
    _, s_dy = sps.csd(d, y, fs, **kw)
    _, coh = sps.coherence(d, y, fs, **kw)
    return FrequencyResponse(2 * math.pi * f[lines], s_dy[lines] / s_dd[lines], coh[lines])


def without_drift(y: np.ndarray, n_p: int) -> np.ndarray:
    """``y`` (whole periods of ``n_p`` samples of a periodic excitation's response) less the straight-line
    drift its period means show (least squares over two or more periods; one period: unchanged).

    A drift is not periodic: within each one-period Welch segment a ramp leaks into every line, most into
    the lowest (its DFT falls as 1/k), the same in every period, so averaging does not remove it. The
    response to the excitation has the same mean in every period, so the period means' slope is the
    drift's alone. Measured on JSBSim (the fuel burnt, 1.26 lb per period, lightens the c172p): NDI's
    thrust command falls 0.25 lbf and the pitch attitude 0.009 deg per 125.7 s period, which moved the throttle loop's
    estimate at 0.05 rad/s by 4 dB and 20 deg and its phase at 2.85 rad/s by 8 deg (errors halving when
    the injection is doubled)."""
    periods = len(y) // n_p
    if periods < 2:
        return y
    k = np.arange(periods)
    means = y[:periods * n_p].reshape(periods, n_p).mean(axis=1)
    slope = np.polyfit(k * n_p, means, 1)[0]  # per sample
    return y - slope * (np.arange(len(y)) - 0.5 * (len(y) - 1))


def two_signal_response(d: np.ndarray, sent: np.ndarray, returned: np.ndarray, dt: float,
                        excitation: Excitation) -> FrequencyResponse:
    """The broken-loop response ``L = -G_{d->returned} / G_{d->sent}`` (module docstring), the coherence
    the lower of the two at each frequency."""
    ge = h1_response(d, sent, dt, excitation)
    gr = h1_response(d, returned, dt, excitation)
    return FrequencyResponse(ge.omega_rad_s, -gr.response / ge.response, np.minimum(ge.coherence, gr.coherence))


# --------------------------------------------------------------------------------------------- injection

class InjectedController:
    """A :class:`~controllers.base.Controller` that flies ``inner`` with ``signal(t)`` injected at
    ``break_point`` (module docstring), and records, every step, the injection, the signal sent into the
    broken element (``e``) and the signal returned (``u_c`` or ``y``) as telemetry
    (``sweep_injection``, ``sweep_sent``, ``sweep_returned``, internal units) after the inner controller's.

    At a plant input (elevator, throttle) the compiled loops fly it as ``inner`` with the injection in their
    step (:meth:`injection_table`), when ``inner`` has a compiled form; at a sensed signal (theta, U) the
    Python loop flies it. Other attributes are read from ``inner`` (never private ones).
    """

    TELEMETRY = ("sweep_injection", "sweep_sent", "sweep_returned")

    def __init__(self, inner: Controller, break_point: str, signal: Callable[[float], float]) -> None:
        if break_point not in BREAK_POINTS:
            raise ValueError(f"break point {break_point!r}: one of {', '.join(BREAK_POINTS)}")
        clash = set(self.TELEMETRY) & set(inner.telemetry_names)
        if clash:
            raise ValueError(f"the controller already logs {sorted(clash)}")
        self.inner, self.break_point, self.signal = inner, break_point, signal
        self.name = inner.name
        self.telemetry_names = tuple(inner.telemetry_names) + self.TELEMETRY
        self._last = (math.nan, math.nan, math.nan)

    def __getattr__(self, name: str):
        if name.startswith("_") or name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def _sensed(self, t: float, obs: Observation) -> tuple[Observation, float, float, float]:
        d = self.signal(t)
        s = obs.state
        if self.break_point == "theta":
            seen = LongitudinalState(s.U, s.W, s.Q, s.theta + d)
            sent, returned = seen.theta, s.theta
        else:
            seen = LongitudinalState(s.U + d, s.W, s.Q, s.theta)
            sent, returned = seen.U, s.U
        return Observation(seen, obs.Udot, obs.Qdot, obs.controls), d, sent, returned

    def reset(self, model, observation: Observation) -> None:
        """Reset the inner controller (on what it senses, with an output injection)."""
        if self.break_point in ("theta", "U"):
            observation = self._sensed(0.0, observation)[0]
        self.inner.reset(model, observation)
        self._last = (math.nan, math.nan, math.nan)

    def update(self, t: float, obs: Observation, ref: Reference, dt: float) -> Controls:
        """The inner controller's command with the injection at the break point, recorded."""
        if self.break_point in ("theta", "U"):
            seen, d, sent, returned = self._sensed(t, obs)
            cmd = self.inner.update(t, seen, ref, dt)
        else:
            cmd = self.inner.update(t, obs, ref, dt)
            d = self.signal(t)
            if self.break_point == "elevator":
                returned = cmd.elevator
                cmd = Controls(cmd.elevator + d, cmd.thrust)
                sent = cmd.elevator
            else:
                returned = cmd.thrust
                cmd = Controls(cmd.elevator, cmd.thrust + d)
                sent = cmd.thrust
        self._last = (d, sent, returned)
        return cmd

    def injection_table(self, t: np.ndarray) -> tuple[Controller, np.ndarray] | None:
        """What the compiled loops fly (:func:`harness.loop.step.prepare_run`): the inner controller and the
        injection at the steps ``t`` (:data:`harness.loop.step.INJECTION_INPUTS`), or None at a sensed signal."""
        code = INJECTION_INPUTS.get(self.break_point)
        if code is None:
            return None
        return self.inner, np.array([code, *(self.signal(float(tk)) for tk in t)])

    def set_model(self, model) -> None:
        """Hand a model-error failure's model to the inner controller."""
        self.inner.set_model(model)

    def telemetry(self) -> tuple[float, ...]:
        """The inner controller's telemetry, then the injection, the sent and the returned signal."""
        return tuple(self.inner.telemetry()) + self._last


class SweptReference:
    """The scenario's reference with ``signal(t)`` added to the pitch command (rad)."""

    def __init__(self, base: Callable[[float], Reference], signal: Callable[[float], float]) -> None:
        self.base, self.signal = base, signal

    def __call__(self, t: float) -> Reference:
        r = self.base(t)
        return Reference(r.U, r.theta + self.signal(t))


# --------------------------------------------------------------------------------------------- sweeps

@dataclass
class LoopSweep:
    """A broken-loop sweep: the response ``L`` at ``break_point``, the run that flew it and its excitation."""

    break_point: str
    response: FrequencyResponse
    run: RunResult
    excitation: Excitation
    wall_s: float = 0.0


@dataclass
class PitchSweep:
    """A pitch-command sweep: theta/theta_cmd, theta/elevator (the achieved elevator, rad/rad) and the flight
    path's response to attitude gamma/theta (``1 / (T_theta2 s + 1)`` for the short-period approximation),
    the run and its excitation; ``airspeed_fps`` the trim's true airspeed."""

    theta_cmd: FrequencyResponse
    theta_elevator: FrequencyResponse
    flight_path: FrequencyResponse
    run: RunResult
    excitation: Excitation
    airspeed_fps: float
    g_fps2: float
    wall_s: float = 0.0
    info: dict = field(default_factory=dict)


def _setup(sc: Scenario, plant_kind: str | None):
    plant_kind = plant_kind or sc.plant
    aircraft = load_aircraft(model_aircraft(sc, plant_kind))
    trim = trim_plant(plant_kind, aircraft, sc)
    model = controller_model(aircraft, sc.trim.airspeed_fps, sc.trim.altitude_ft)
    return plant_kind, aircraft, trim, model, controller_settings(sc, aircraft), scenario_layer(sc, aircraft, model)


def _fly(sc, plant_kind, aircraft, controller, model, trim, reference, duration_s, layer,
         require_ok: bool = True) -> RunResult:
    plant = make_plant(plant_kind, aircraft, sc)
    try:
        result = simulate(plant, controller, model, trim, initial_state(trim, sc), reference, duration_s, sc.dt_s,
                          layer)
    finally:
        plant.close()
    if require_ok and result.status != "ok":
        raise SweepError(f"the sweep's run ended {result.status}: {result.reason}")
    return result


def sweep_loop(sc: Scenario, controller_entry: str, plant_kind: str | None = None, break_point: str = "elevator",
               excitation: Excitation | None = None) -> LoopSweep:
    """The broken-loop frequency response of ``controller_entry`` at ``break_point``, by a sweep in the
    nonlinear simulation about the plant's trim.

    The plant, trim, controllers' model, controller and layer (the scenario's failures, sensors and
    atmosphere) are built as :func:`harness.run.run_scenario` builds them, and the run starts where its
    runs start (:func:`harness.run.initial_state`: the trim plus the scenario's ``initial_offset``, which
    the settling time must outlast); the scenario's commands are not flown (the reference is the trim).
    The controller keeps adapting during the sweep (an adaptive controller's response is then that of its
    adapting loop; the adaptation is not frozen).

    Parameters
    ----------
    sc : the scenario (its ``dt_s`` is the step)
    controller_entry : a controller entry (``ndi``, ``snac_ndi+abc``...)
    plant_kind : ``"analytic"`` or ``"jsbsim"``; default the scenario's
    break_point : one of :data:`BREAK_POINTS`
    excitation : default a :class:`Multisine` of :data:`DEFAULT_AMPLITUDE`'s size, 60 lines over
        0.05-10 rad/s (NDI's elevator loop crosses over near 0.17 rad/s), 30 s to settle, 3 analysed
        periods of 125.7 s, 5 s of fade-out: 412 s simulated (the whole sweep about 0.6 s in the analytic
        compiled loop, 4.3 s in the Python loop)

    Returns
    -------
    the :class:`LoopSweep`; ``response`` is L(jw) in the negative-feedback convention (-1 the critical
    point), so its margins are python-control's (``control.stability_margins(response.to_frd())``)

    Raises
    ------
    SweepError : the run diverged or failed
    """
    import time

    if break_point not in BREAK_POINTS:
        raise ValueError(f"break point {break_point!r}: one of {', '.join(BREAK_POINTS)}")
    excitation = excitation or Multisine(omega_min_rad_s=0.05, amplitude=DEFAULT_AMPLITUDE[break_point])
    plant_kind, aircraft, trim, model, settings, layer = _setup(sc, plant_kind)
    signal = SampledSignal(sc.dt_s, excitation.samples(sc.dt_s))
    controller = InjectedController(registry.build(controller_entry, settings), break_point, signal)
    t0 = time.perf_counter()
    run = _fly(sc, plant_kind, aircraft, controller, model, trim, ReferenceSchedule(trim),
               excitation.duration_s(sc.dt_s), layer)
    wall = time.perf_counter() - t0
    tel = run.telemetry
    response = two_signal_response(tel["sweep_injection"], tel["sweep_sent"], tel["sweep_returned"], sc.dt_s,
                                   excitation)
    return LoopSweep(break_point, response, run, excitation, wall)


class GainAtBreak:
    """A :class:`~controllers.base.Controller` that flies ``inner`` with a gain ``k`` at a plant-input break
    point: the command's deviation from the controllers' model trim times ``k`` (what a gain margin of
    20 log10 k dB says the loop can take). Not a compiled controller: the Python loop flies it."""

    def __init__(self, inner: Controller, break_point: str, k: float) -> None:
        if break_point not in ("elevator", "throttle"):
            raise ValueError(f"break point {break_point!r}: elevator or throttle")
        self.inner, self.break_point, self.k = inner, break_point, float(k)
        self.name, self.telemetry_names = inner.name, tuple(inner.telemetry_names)
        self._trim = Controls(0.0, 0.0)

    def __getattr__(self, name: str):
        if name.startswith("_") or name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, model, observation: Observation) -> None:
        """Reset the inner controller; the trim commands are the model's."""
        self._trim = Controls(model.det, model.Tt)
        self.inner.reset(model, observation)

    def update(self, t: float, obs: Observation, ref: Reference, dt: float) -> Controls:
        """The inner controller's command, its deviation from the trim times ``k`` at the break point."""
        c, k, tr = self.inner.update(t, obs, ref, dt), self.k, self._trim
        if self.break_point == "elevator":
            return Controls(tr.elevator + k * (c.elevator - tr.elevator), c.thrust)
        return Controls(c.elevator, tr.thrust + k * (c.thrust - tr.thrust))

    def telemetry(self) -> tuple[float, ...]:
        """The inner controller's telemetry."""
        return self.inner.telemetry()


def fly_with_gain(sc: Scenario, controller_entry: str, k: float, plant_kind: str | None = None,
                  break_point: str = "elevator") -> RunResult:
    """The scenario's commands flown by ``controller_entry`` with the gain ``k`` at ``break_point``
    (:class:`GainAtBreak`), measured and judged like a run of :func:`harness.run.run_scenario`: the
    nonlinear check of a linear gain margin (tests/test_margins.py)."""
    from harness.run import criteria_for, judge_run, reference_schedule

    plant_kind, aircraft, trim, model, settings, layer = _setup(sc, plant_kind)
    controller = GainAtBreak(registry.build(controller_entry, settings), break_point, k)
    run = _fly(sc, plant_kind, aircraft, controller, model, trim, reference_schedule(sc, trim), sc.duration_s, layer,
               require_ok=False)  # a diverged run is an answer here
    judge_run(run, sc.model_copy(update={"analysis": sc.analysis.model_copy(update={"margins": False})}),
              criteria_for(sc), aircraft, trim)
    return run


def sweep_pitch_response(sc: Scenario, controller_entry: str, plant_kind: str | None = None,
                         excitation: Excitation | None = None) -> PitchSweep:
    """The closed-loop pitch-attitude response theta/theta_cmd of ``controller_entry``, by a sweep added to
    the pitch command (the reference the controller reads) about the plant's trim.

    The controller is the registry's own (not wrapped), so a compiled loop flies it where one can. With
    SNAC-NDI's ``commanded`` and ``sensed`` readings every step of a swept command is a new command (its
    reference model restarts at each, and its commanded equilibrium is solved at each); that is the
    controller's design, not the sweep's. Measured: ``snac_ndi`` fails at t = 0.81 s, its equilibrium
    solve (:func:`aircraft_models.trim.steady_state`) reporting "not making good progress" for a command
    1e-4 rad off the trim although its residual is 7e-15 (xtol 1e-13 cannot be met there).

    Parameters
    ----------
    sc, controller_entry, plant_kind : as :func:`sweep_loop`
    excitation : default a :class:`Multisine` of 0.5 deg, 100 lines over 0.1-40 rad/s (1797A's
        equivalent-system fit is over 0.1-10 rad/s; the phase delay needs the phase at twice omega_180),
        30 s to settle, 3 analysed periods of 62.8 s, 5 s of fade-out (224 s)

    Returns
    -------
    the :class:`PitchSweep`

    Raises
    ------
    SweepError : the run diverged or failed
    """
    import time

    excitation = excitation or Multisine(omega_min_rad_s=0.1, omega_max_rad_s=40.0, n_lines=100,
                                         amplitude=DEFAULT_AMPLITUDE["theta_cmd"])
    plant_kind, aircraft, trim, model, settings, layer = _setup(sc, plant_kind)
    signal = SampledSignal(sc.dt_s, excitation.samples(sc.dt_s))
    controller = registry.build(controller_entry, settings)
    t0 = time.perf_counter()
    run = _fly(sc, plant_kind, aircraft, controller, model, trim, SweptReference(ReferenceSchedule(trim), signal),
               excitation.duration_s(sc.dt_s), layer)
    wall = time.perf_counter() - t0
    c, dt = run.channels, sc.dt_s
    d = signal.values[: len(run.t)]
    theta = np.radians(c["theta_deg"])
    gamma = theta - np.arctan2(c["W_fps"], c["U_fps"])
    th_cmd = h1_response(d, np.radians(c["theta_ref_deg"]), dt, excitation)
    th = h1_response(d, theta, dt, excitation)
    de = h1_response(d, np.radians(c["elevator_deg"]), dt, excitation)
    ga = h1_response(d, gamma, dt, excitation)
    ratio = FrequencyResponse  # theta/theta_cmd, theta/elevator, gamma/theta: ratios of H1 estimates against d
    return PitchSweep(ratio(th.omega_rad_s, th.response / th_cmd.response, np.minimum(th.coherence, th_cmd.coherence)),
                      ratio(th.omega_rad_s, th.response / de.response, np.minimum(th.coherence, de.coherence)),
                      ratio(th.omega_rad_s, ga.response / th.response, np.minimum(ga.coherence, th.coherence)),
                      run, excitation, float(trim.airspeed_fps), float(aircraft.mass.g_fps2), wall)
