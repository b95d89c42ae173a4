"""SNAC-aided NDI, Eqs. 26-32 and Sec. III.C steps 1-7.

NDI whose gains ku(t), kq(t), ktheta(t) are chosen online so that its output
dynamics mimic the optimal SNAC regulator. An online reference model (the
controllers' model of Eq. 7, flown by the SNAC regulator of Eq. 14) starts, at
every new command, from the aircraft's offset from that command and is regulated
to trim; along its trajectory each step the gains minimise

.. math::

    J_{D1} = \\tfrac12 (\\dot y_1^* - \\dot y_1)^2 r_1 + \\tfrac12 r_2 (k_u(t) - k_u(t-\\Delta t))^2
    \\qquad (28)

    J_{D2} = \\tfrac12 (\\ddot y_2^* - \\ddot y_2)^2 r_1
             + \\tfrac12 r_2 [(k_q(t) - k_q(t-\\Delta t))^2 + (k_\\theta(t) - k_\\theta(t-\\Delta t))^2]  \\qquad (30)

with NDI's output dynamics :math:`\\dot y_1 = -k_u y_1`, :math:`\\ddot y_2 = -k_q s - k_\\theta y_2`
(Eqs. 27, 31) and the SNAC model's :math:`\\dot y_1^*, \\ddot y_2^*`. ``s`` is the signal kq
multiplies: dy2/dt (Eq. 23) or x3 (Eq. 34), as in :mod:`controllers.ndi`. Eq. 29 is
the exact minimiser of Eq. 28; Eq. 32 gives each of kq, ktheta in terms of the
other, and is solved here as the 2x2 linear system it is, which is its exact
minimiser. Before an update the gains must pass the Hurwitz test (ku > 0; kq > 0,
ktheta > 0 for s^2 + kq s + ktheta), here with a margin (no gain below ``min_gains``, default
0.1/0.5/1.0: with the bare k > 0 the pitch gains sink towards 0 in regulation), and a
bounded-variation rule (the paper: the change must be
"bounded and small", else ku(t - dt) is used), a scenario setting ``snac_ndi.gain_change``:

- ``clip`` (default): each gain moves towards its Eqs. 29/32 value by at most ``max_per_step``;
- ``reject``: an update that would move any gain of a loop by more than ``max_per_step`` is
  refused whole and the previous gains kept (counted in ``gain_rejections``).

docs/interpretation.md section 9 gives the scan that chose the default.

Step 3 of Sec. III.C is read three ways; the controller names say which:

========================  ==================  =============================================
controller                ``reference_model``  the SNAC reference model
========================  ==================  =============================================
``snac_ndi``              ``commanded``     step 3 as written: a simulation of its own; at
                                            each new command its states are assigned to the
                                            commanded point (the model's steady state at the
                                            commanded U, theta, as a deviation from trim) and
                                            SNAC regulates it to trim. With no command (the
                                            regulation cases) it starts at the aircraft's state.
``snac_ndi_offset``       ``offset``        the project's earlier reading: restarted at each
                                            command at the aircraft's offset from the command,
                                            [e1, x2, x3, e2] (the negative of the command)
``snac_ndi_sensed``       ``sensed``        SNAC evaluated every step at the aircraft's sensed
                                            deviation from the commanded point
========================  ==================  =============================================

docs/reproduction/report.md sets them beside the paper.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    import numpy as np

from aircraft_models.affine import AffineModel, fg_kernel
from aircraft_models.jit import kernel
from aircraft_models.states import Observation
from aircraft_models.trim import nearest_steady_point

from .base import ControllerSettings, Gains, Reference
from .ndi import Inverse, NDIController, PitchRateFeedback
from .snac import critic_kernel, eq14

__all__ = ["CostateMap", "GAIN_CHANGE_RULES", "REFERENCE_MODELS", "SNACNDIController", "advance_model_kernel",
           "commanded_from_settings", "gain_ku", "gains_kq_ktheta", "offset_from_settings", "select_gains_kernel",
           "sensed_from_settings", "snac_rates_kernel"]


class CostateMap(Protocol):
    """What SNAC-NDI needs of the trained critic (:class:`controllers.snac.Critic`)."""

    def costate(self, x1: float, x2: float, x3: float, x4: float) -> tuple[float, float, float, float]:
        """lambda(X), the costate of Eq. 14, for one normalised state."""

    rc: tuple[float, float]
    flat: np.ndarray  # the weights as one array, and their layout, for the compiled forward pass
    shapes: np.ndarray


@kernel
def gain_ku(ku_prev: float, y1: float, y1dot_star: float, r1: float, r2: float) -> float:
    """Eq. 29: the ku minimising Eq. 28."""
    return (r2 * ku_prev - r1 * y1dot_star * y1) / (r1 * y1 * y1 + r2)


@kernel
def gains_kq_ktheta(kq_prev: float, kth_prev: float, s: float, y2: float, y2ddot_star: float,
                    r1: float, r2: float) -> tuple[float, float]:
    """Eq. 32, solved jointly: the (kq, ktheta) minimising Eq. 30.

    Stationarity gives  (r1 s^2 + r2) kq + r1 s y2 kth = r2 kq_prev - r1 y2ddot* s  and
    r1 s y2 kq + (r1 y2^2 + r2) kth = r2 kth_prev - r1 y2ddot* y2.
    """
    a11, a12, a22 = r1 * s * s + r2, r1 * s * y2, r1 * y2 * y2 + r2
    b1, b2 = r2 * kq_prev - r1 * y2ddot_star * s, r2 * kth_prev - r1 * y2ddot_star * y2
    det = a11 * a22 - a12 * a12  # = r2 (r1 (s^2 + y2^2) + r2) > 0
    return (b1 * a22 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det


REFERENCE_MODELS = ("commanded", "offset", "sensed")
GAIN_CHANGE_RULES = ("clip", "reject")


@kernel
def _toward(prev: float, new: float, lim: float) -> float:
    """``new`` with its change from ``prev`` clipped to +-lim."""
    return prev + min(max(new - prev, -lim), lim)


@kernel
def snac_rates_kernel(c, flat, shapes, rc, x1, x2, x3, x4, buf=None):
    """X' = F + G U* of the reference model (Eq. 7) under the SNAC regulator (Eq. 14); ``buf`` the critic's
    room to work in (:func:`~controllers.snac.critic_kernel`)."""
    F, G = fg_kernel(c, x1, x2, x3, x4)
    u1, u2 = eq14(G, critic_kernel(flat, shapes, x1, x2, x3, x4, buf), rc)
    return (F[0] + G[0][0] * u1 + G[0][1] * u2, F[1] + G[1][0] * u1 + G[1][1] * u2,
            F[2] + G[2][0] * u1 + G[2][1] * u2, F[3] + G[3][0] * u1 + G[3][1] * u2)


@kernel
def select_gains_kernel(ku_p, kq_p, kth_p, y1, y1dot_star, s, y2, y2ddot_star, r1, r2, lim, clip,
                        f_ku, f_kq, f_kth):
    """Eqs. 29, 32 with Sec. III.C step 4: the new (ku, kq, ktheta) from the previous ones and
    the number of loops whose update was refused (0, 1 or 2).

    ``clip``: each gain moves towards its optimum by at most ``lim`` and not below the floor
    (f_ku, f_kq, f_kth); otherwise (``reject``) a loop's update moving a gain by more than ``lim`` is
    refused whole. Then the Hurwitz test with the floor as margin keeps a loop's previous gains when
    it fails."""
    ku = gain_ku(ku_p, y1, y1dot_star, r1, r2)
    kq, kth = gains_kq_ktheta(kq_p, kth_p, s, y2, y2ddot_star, r1, r2)
    if clip:  # bounded variation: move at most lim towards the optimum, not below the floor
        ku = max(_toward(ku_p, ku, lim), min(f_ku, ku_p))
        kq = max(_toward(kq_p, kq, lim), min(f_kq, kq_p))
        kth = max(_toward(kth_p, kth, lim), min(f_kth, kth_p))
    rejected = 0
    ku_n, kq_n, kth_n = ku_p, kq_p, kth_p
    if ku > 0.0 and ku >= min(f_ku, ku_p) and abs(ku - ku_p) <= lim + 1e-12:
        ku_n = ku
    else:
        rejected += 1
    if (kq > 0.0 and kth > 0.0 and kq >= min(f_kq, kq_p) and kth >= min(f_kth, kth_p)
            and abs(kq - kq_p) <= lim + 1e-12 and abs(kth - kth_p) <= lim + 1e-12):
        kq_n, kth_n = kq, kth
    else:
        rejected += 1
    return ku_n, kq_n, kth_n, rejected


@kernel
def advance_model_kernel(c, flat, shapes, rc, x1, x2, x3, x4, d1, d2, d3, d4, dt, buf=None):
    """The reference model one step on (RK2 from the rates ``d`` at X: smooth, short step)."""
    m = snac_rates_kernel(c, flat, shapes, rc, x1 + 0.5 * dt * d1, x2 + 0.5 * dt * d2,
                          x3 + 0.5 * dt * d3, x4 + 0.5 * dt * d4, buf)
    return x1 + dt * m[0], x2 + dt * m[1], x3 + dt * m[2], x4 + dt * m[3]


class SNACNDIController(NDIController):
    """Eq. 26: NDI with gains scheduled by the SNAC reference model (optionally with ABC)."""

    def __init__(self, critic: CostateMap, gains: Gains, *, inverse: Inverse, pitch_rate_feedback: PitchRateFeedback,
                 r1: float, r2: float, max_gain_change: float, gain_change_rule: str, min_gains: Gains,
                 reference_model: str = "commanded", adaptation=None, name: str = "snac_ndi") -> None:
        super().__init__(gains, inverse, pitch_rate_feedback, adaptation, name)
        if reference_model not in REFERENCE_MODELS:
            raise ValueError(f"unknown reference_model {reference_model!r}; known: {', '.join(REFERENCE_MODELS)}")
        if gain_change_rule not in GAIN_CHANGE_RULES:
            raise ValueError(f"unknown gain-change rule {gain_change_rule!r}; known: {', '.join(GAIN_CHANGE_RULES)}")
        self.reference_model, self.rule = reference_model, gain_change_rule
        # Hurwitz test with a margin: no gain below min_gains (zeros: the paper's k > 0)
        self.floor = min_gains
        self.critic, self.r1, self.r2, self.max_change = critic, float(r1), float(r2), float(max_gain_change)
        self.floor = Gains(*map(float, min_gains))
        self.initial_gains = gains
        self.telemetry_names = ("ku", "kq", "ktheta", "gain_rejections", "model_x1", "model_x4") + (
            adaptation.telemetry_names if adaptation else ())

    def reset(self, model: AffineModel, observation: Observation) -> None:
        """Start a run with ``model`` (:meth:`Controller.reset`). The gains restart from the initial ones."""
        super().reset(model, observation)
        self.gains = self.initial_gains
        self.rejections = 0
        self._xm: list[float] | None = None
        self._ref: Reference | None = None
        #: the SNAC reference model's model: nominal, it stays when the controller's model changes
        self.snac_model = model

    def commanded_equilibrium(self, ref: Reference) -> tuple[float, float, float, float]:
        """The model's steady state at the commanded (U, theta), normalised about its trim. A command without
        one (the actuators cannot hold it) is flown to the nearest that exists, the farthest point towards it
        along the straight line from the trim (:func:`aircraft_models.trim.nearest_steady_point`)."""
        n = self.snac_model.norm
        t = n.trim
        ss, _ = nearest_steady_point(self.snac_model.aircraft, t, ref.U, ref.theta, t.altitude_ft)
        return tuple(n.state_to_normalised(ss.state).tolist())  # zeros at the trim

    def _snac_rates(self, xm: list[float]) -> tuple[float, ...]:
        """X' = F + G U* of the reference model under the SNAC regulator (Eq. 14)."""
        c = self.critic
        return snac_rates_kernel(self.snac_model.c, c.flat, c.shapes, c.rc, xm[0], xm[1], xm[2], xm[3])

    def current_gains(self, t: float, x: tuple[float, ...], e1: float, e2: float, ref: Reference,
                      dt: float) -> Gains:
        """The gains of this step, from the SNAC reference model (Eqs. 26-32), clipped or rejected and floored."""
        new_command = ref != self._ref
        first = self._ref is None
        self._ref = ref
        if self.reference_model == "sensed":
            # SNAC evaluated at the aircraft's deviation from the commanded equilibrium
            if new_command:
                self._x_ss = self.commanded_equilibrium(ref)
            self._xm = [a - b for a, b in zip(x, self._x_ss)]
        elif new_command and self.reference_model == "offset":
            self._xm = [e1, x[1], x[2], e2]  # the aircraft's offset from the command
        elif new_command:
            # step 3: the model's states are assigned to the commanded value, and SNAC regulates them to
            # trim; at the start of a run with no command (regulation) the model starts where the aircraft is
            trimmed = abs(e1 - x[0]) < 1e-12 and abs(e2 - x[3]) < 1e-12
            self._xm = list(x) if first and trimmed else list(self.commanded_equilibrium(ref))
        xm = self._xm
        xdot = self._snac_rates(xm)
        q_over_th = self._inv.q_over_th
        y1, y1dot_star = xm[0], xdot[0]
        y2, y2ddot_star = xm[3], xdot[2] * q_over_th
        s = xm[2] * q_over_th if self._prf == "eq23" else xm[2]
        g, f = self.gains, self.floor
        ku, kq, kth, rejected = select_gains_kernel(g.ku, g.kq, g.ktheta, y1, y1dot_star, s, y2, y2ddot_star,
                                                    self.r1, self.r2, self.max_change, self.rule == "clip",
                                                    f.ku, f.kq, f.ktheta)
        self.rejections += rejected
        g = self.gains = Gains(ku, kq, kth)
        if self.reference_model != "sensed":
            c = self.critic
            self._xm = list(advance_model_kernel(self.snac_model.c, c.flat, c.shapes, c.rc, *xm, *xdot, dt))
        return g

    def telemetry(self) -> tuple[float, ...]:
        """(ku, kq, ktheta, gain rejections so far, the reference model's x1 and x4), then the bias corrector's."""
        g = self.gains
        return (g.ku, g.kq, g.ktheta, float(self.rejections), self._xm[0], self._xm[3]) + (
            self.adaptation.telemetry() if self.adaptation else ())


def _from_settings(settings: ControllerSettings, adaptation, label: str, reference_model: str) -> SNACNDIController:
    from .snac import cached_critic

    return SNACNDIController(cached_critic(settings.aircraft), settings.gains, inverse=settings.inverse,  # type: ignore[arg-type]
                             pitch_rate_feedback=settings.pitch_rate_feedback,  # type: ignore[arg-type]
                             r1=settings.r1, r2=settings.r2,
                             max_gain_change=settings.max_gain_change, gain_change_rule=settings.gain_change_rule,
                             min_gains=settings.min_gains, reference_model=reference_model, adaptation=adaptation,
                             name=label)


def commanded_from_settings(settings: ControllerSettings, adaptation, label: str) -> SNACNDIController:
    """The registry's factory for ``snac_ndi`` (step 3 as written)."""
    return _from_settings(settings, adaptation, label, "commanded")


def offset_from_settings(settings: ControllerSettings, adaptation, label: str) -> SNACNDIController:
    """The registry's factory for ``snac_ndi_offset``."""
    return _from_settings(settings, adaptation, label, "offset")


def sensed_from_settings(settings: ControllerSettings, adaptation, label: str) -> SNACNDIController:
    """The registry's factory for ``snac_ndi_sensed``."""
    return _from_settings(settings, adaptation, label, "sensed")
