"""Adaptive bias correctors, Eqs. 38-39: one bias neuron per loop, added to NDI's pseudo-controls.

.. math::

    W_{k+1} = W_k - \\sigma W_k + \\eta E_k, \\qquad \\upsilon_{ADD} = W   \\qquad (38)

Three modelling errors ``E`` are implemented; they differ in what they blame on the model:

- :class:`DesiredAccelerationCorrector` (suffix ``+abc_desired``), Eq. 39 as the paper
  writes it: :math:`E = \\dot X^{des} - \\dot X^{act}`, the previous step's desired acceleration
  (before correction) minus the measured one. Behind the 4 deg/s elevator rate limit, the servo
  and the engine lag, the achieved acceleration lags the desired one in every manoeuvre, so
  this corrector also learns the actuators' lag as model error; with the per-sample pitch
  rate 0.13 that lag feeds back into an oscillation in ordinary flight (docs/interpretation.md,
  section 11).
- :class:`CommandedControlsCorrector` (suffix ``+abc``, the default): Eq. 39 hedged by the
  actuators the controllers' model knows, :math:`E = \\hat{\\dot X}(X, \\hat u) - \\dot X^{act} - W`, with
  :math:`\\hat u` the controller's own commands passed through its model of the actuators: the
  elevator's rate limiter, servo (Eq. 40) and travel limits
  (:func:`aircraft_models.actuators.elevator_model_kernel`) and the engine's lag (Eq. 41,
  :func:`engine_model_kernel`). This is pseudo-control hedging (Johnson and Calise) with the
  actuator *model's* output: Eq. 39's error is this one plus the hedge
  :math:`\\hat{\\dot X}(X, u_{cmd}) - \\hat{\\dot X}(X, \\hat u)`, the part the modelled actuators explain, which
  it drops. It does not learn the modelled lag, and everything between the modelled surface and
  the measured acceleration is model error: an elevator offset, lost effectiveness, a thrust
  loss, a c.g.-like Cm_alpha shift, a mass or inertia error (benchmarks/abc_candidates.py).
- :class:`AchievedControlsCorrector` (suffix ``+abc_achieved``, the default of issue 13): the same
  error with the *achieved* elevator, the sensed surface position (``observation.controls``), in
  place of the modelled one. It does not learn an unmodelled actuator lag either, but it cannot
  see an elevator offset: the sensed surface already contains it.

Thrust is not sensed on an aircraft, and the plants' achieved thrust already contains an engine
failure (it is what acts on the airframe), so both hedged correctors take the expected thrust from
the controller's model of the engine (Eq. 41: clip, then a first-order lag of its own commands, or two
in series for an engine identified so, ``engine_lag_stages: 2``).
Their weights are clipped to ``max_weight_*``.

Learning-rate reading (all three): the neuron is updated once per control step; eta and sigma are
per sample, as in the discrete-time WSU bias corrector the paper cites (section 6 of
docs/interpretation.md). For the hedged correctors this makes W a first-order filter
of the model error with time constant dt/eta: 1 s on the velocity loop (eta 0.01), 0.077 s on
the pitch loop (eta 0.13), at dt 0.01 s. Units: ft/s^2 (velocity), deg/s^2 (pitch).
"""
from __future__ import annotations

import math

from aircraft_models.actuators import Actuators, elevator_model_kernel, servo_substeps
from aircraft_models.affine import fg_kernel, pitch_beyond_kernel
from aircraft_models.jit import kernel
from aircraft_models.states import Controls, Observation

__all__ = ["AchievedControlsCorrector", "CommandedControlsCorrector", "DesiredAccelerationCorrector",
           "apply_bias_kernel", "desired_update_kernel", "engine_model_kernel", "model_error_update_kernel"]


@kernel
def apply_bias_kernel(nu1, nu3, xs0, xs2, w_u, w_q):
    """Eq. 38: upsilon_ADD = W added to the pseudo-controls; in (ft/s^2, deg/s^2), back to normalised."""
    return (nu1 * xs0 + w_u) / xs0, math.radians(math.degrees(nu3 * xs2) + w_q) / xs2


@kernel
def desired_update_kernel(w_u, w_q, last_u, last_q, Udot, Qdot, sigma, eta_u, eta_q):
    """Eqs. 38-39 as written: E = previous desired acceleration - measured one (ft/s^2, deg/s^2)."""
    w_u += -sigma * w_u + eta_u * (last_u - Udot)
    w_q += -sigma * w_q + eta_q * (last_q - math.degrees(Qdot))
    return w_u, w_q


@kernel
def engine_model_kernel(thrust, stage, thrust_cmd_clipped, dt, inv_tau, two_stage):
    """Eq. 41 over one step (exact for a held command), once or ``two_stage`` twice in series (the
    first lag's output ``stage``): the engine model's (thrust, stage), lbf."""
    h = dt * inv_tau
    e = math.exp(-h)
    if not two_stage:
        return thrust + (1.0 - e) * (thrust_cmd_clipped - thrust), thrust_cmd_clipped
    c = thrust_cmd_clipped
    return c + ((thrust - c) + (stage - c) * h) * e, c + (stage - c) * e


@kernel
def model_error_update_kernel(c, trim4, xs, trim_u, us, w_u, w_q, x1, x2, x3, x4, de_achieved, thrust_model,
                           Udot, Qdot, sigma, eta_u, eta_q, w_max_u, w_max_q, wash, cm_alpha2, thrust_seen):
    """Eqs. 38-39 with the hedged error E = model acceleration (Eq. 6) for the controls (``de_achieved``
    rad, ``thrust_model`` lbf: the sensed surface for ``+abc_achieved``, the modelled one for ``+abc``)
    - measured acceleration - W, the model's pitch acceleration with the prop wash of an identified
    aircraft beyond Eq. 6 (``wash``, ``cm_alpha2``: :func:`~aircraft_models.affine.pitch_beyond_kernel`), at the
    achieved thrust
    ``thrust_seen``, as NDI's inversion takes it (:func:`~controllers.ndi.invert_exact_kernel`), so that
    the error learnt is the one the inversion leaves. Returns (w_u, w_q, e_u, e_q) in ft/s^2, deg/s^2."""
    u1 = (de_achieved - trim_u[0]) / us[0]
    u2 = (thrust_model - trim_u[1]) / us[1]
    F, G = fg_kernel(c, x1, x2, x3, x4)
    Udot_model = (F[0] + G[0][0] * u1 + G[0][1] * u2) * xs[0]
    f, k = pitch_beyond_kernel(c, x1, x2, wash, cm_alpha2, thrust_seen)
    Qdot_model = math.degrees((F[2] + G[2][0] * u1 + G[2][1] * u2 + f + k * de_achieved) * xs[2])
    e_u = Udot_model - Udot - w_u
    e_q = Qdot_model - math.degrees(Qdot) - w_q
    w_u = min(max(w_u - sigma * w_u + eta_u * e_u, -w_max_u), w_max_u)
    w_q = min(max(w_q - sigma * w_q + eta_q * e_q, -w_max_q), w_max_q)
    return w_u, w_q, e_u, e_q


class DesiredAccelerationCorrector:
    """Eqs. 38-39 as written: E = previous desired acceleration - measured acceleration."""

    telemetry_names = ("abc_w_velocity", "abc_w_pitch")

    def __init__(self, learning_rate_velocity: float, learning_rate_pitch: float, *, sigma: float) -> None:
        """Per-sample learning rates and sigma-modification of Eq. 38; no defaults: the scenario schema's
        ``adaptation`` holds them (harness/scenario.py)."""
        self.eta_u, self.eta_q, self.sigma = float(learning_rate_velocity), float(learning_rate_pitch), float(sigma)
        self.reset()

    def reset(self) -> None:
        """Zero the weights for a new run."""
        self.w_u = self.w_q = 0.0  # ft/s^2, deg/s^2
        self._last: tuple[float, float] | None = None  # desired accelerations of the previous step

    def correct(self, obs: Observation, nu1: float, nu3: float, inv, dt: float,
                last_command: Controls | None = None) -> tuple[float, float]:
        """Update the weights from the acceleration the previous command achieved, and return the
        corrected normalised pseudo-controls (x1', x3')."""
        xs = inv.xs
        if self._last is not None and math.isfinite(obs.Udot):
            self.w_u, self.w_q = desired_update_kernel(self.w_u, self.w_q, *self._last, obs.Udot, obs.Qdot,
                                                       self.sigma, self.eta_u, self.eta_q)
        self._last = (nu1 * xs[0], math.degrees(nu3 * xs[2]))
        return apply_bias_kernel(nu1, nu3, xs[0], xs[2], self.w_u, self.w_q)

    def telemetry(self) -> tuple[float, float]:
        """The weights: (w_u ft/s^2, w_q deg/s^2)."""
        return self.w_u, self.w_q


class AchievedControlsCorrector:
    """E = model acceleration for the achieved controls - measured acceleration - W (hedged Eq. 39)."""

    telemetry_names = ("abc_w_velocity", "abc_w_pitch", "abc_e_velocity", "abc_e_pitch")

    def __init__(self, actuators: Actuators, learning_rate_velocity: float, learning_rate_pitch: float, *,
                 sigma: float, max_weight_velocity: float, max_weight_pitch: float) -> None:
        """``actuators`` the engine model's (Eq. 41); learning rates, sigma and the weights' bounds
        (ft/s^2, deg/s^2) per Eq. 38, without defaults: the scenario schema's ``adaptation`` holds them."""
        self.act = actuators
        self.eta_u, self.eta_q, self.sigma = float(learning_rate_velocity), float(learning_rate_pitch), float(sigma)
        self.w_max = (float(max_weight_velocity), float(max_weight_pitch))
        self.reset()

    def reset(self) -> None:
        """Zero the weights and errors for a new run."""
        self.w_u = self.w_q = 0.0  # ft/s^2, deg/s^2
        self.e_u = self.e_q = 0.0
        self._thrust: float | None = None  # the engine model's thrust, lbf...
        self._stage = 0.0  # ...and its first lag's output (a two-stage engine)

    def _expected_thrust(self, obs: Observation, last_command: Controls | None, dt: float) -> float:
        """Eq. 41 run on the controller's own commands: what a healthy engine would deliver now."""
        if self._thrust is None or last_command is None:
            self._thrust = self._stage = obs.controls.thrust  # healthy at the start of a run
        else:
            self._thrust, self._stage = engine_model_kernel(self._thrust, self._stage,
                                                            self.act.clip_thrust(last_command.thrust), dt,
                                                            self.act.inv_tau, self.act.two_stage)
        return self._thrust

    def correct(self, obs: Observation, nu1: float, nu3: float, inv, dt: float,
                last_command: Controls | None = None) -> tuple[float, float]:
        """Update the weights from the acceleration the model predicts for the achieved controls minus the
        measured one, and return the corrected normalised pseudo-controls (x1', x3').
        """
        xs = inv.xs
        thrust = self._expected_thrust(obs, last_command, dt)
        elevator = self._surface(obs, last_command, dt)
        if math.isfinite(obs.Udot) and last_command is not None:
            x = inv.normalised_state(obs)
            tc = inv.trim_controls
            self.w_u, self.w_q, self.e_u, self.e_q = model_error_update_kernel(
                inv.model.c, inv.trim4, xs, (float(tc.elevator), float(tc.thrust)), inv.us, self.w_u, self.w_q,
                *x, elevator, thrust, obs.Udot, obs.Qdot, self.sigma, self.eta_u, self.eta_q,
                *self.w_max, inv.model.wash, inv.model.cm_alpha2, obs.controls.thrust)
        return apply_bias_kernel(nu1, nu3, xs[0], xs[2], self.w_u, self.w_q)

    def _surface(self, obs: Observation, last_command: Controls | None, dt: float) -> float:
        """The elevator the modelling error is formed with (rad): the sensed surface."""
        return obs.controls.elevator

    def telemetry(self) -> tuple[float, float, float, float]:
        """The weights and modelling errors: (w_u ft/s^2, w_q deg/s^2, e_u, e_q)."""
        return self.w_u, self.w_q, self.e_u, self.e_q



class CommandedControlsCorrector(AchievedControlsCorrector):
    """E = model acceleration for the commands through the known actuators - measured acceleration - W
    (hedged Eq. 39, the default ``+abc``)."""

    def reset(self) -> None:
        """Zero the weights and errors; the actuator model starts where the surface is."""
        super().reset()
        self._elevator: tuple[float, float, float] | None = None  # rate limiter output, surface, rate

    def _surface(self, obs: Observation, last_command: Controls | None, dt: float) -> float:
        """Eq. 40 with the rate limiter and travel limits run on the controller's own commands: where a
        healthy elevator would be now (rad)."""
        a = self.act
        if self._elevator is None or last_command is None:
            de = obs.controls.elevator
            self._elevator = (de, de, 0.0)
        else:
            self._elevator = elevator_model_kernel(*self._elevator, last_command.elevator, dt,
                                                   servo_substeps(dt, a.wn), a.rate, a.wn2, a.two_zeta_wn,
                                                   a.de_min, a.de_max)
        return self._elevator[1]


