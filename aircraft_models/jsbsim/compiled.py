"""The JSBSim plant's half of a compiled control step: its arrays, its kernels and its view.

JSBSim steps in C++ and cannot be called from compiled code, so a compiled loop
(:mod:`harness.loop.jsbloop`) reads the properties a step needs into the plant's float array
(``S_*``/``R_*``/``O_*`` slots), calls compiled code for the step, writes the four commands and runs the
FDM's sub-steps from Python. The plant's part of the compiled call is here, in the order
:meth:`~aircraft_models.jsbsim.plant.JSBSimPlant.step` does it: the observation (:func:`observed_kernel`),
the envelope check (:func:`left_envelope_kernel`), the plant's telemetry (:func:`telemetry_kernel`)
and the command's mapping onto JSBSim's controls (:func:`command_kernel`: the elevator faults, the pitch
chain, the thrust-map inversion at the current U, the lateral hold), each through the equation kernel
the plant's own step calls. :meth:`JSBSimPlant.compiled_view` gives the arrays and the FDM's
property nodes as a :class:`JSBSimView`.
"""
from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..jit import kernel
from ..plant import Envelope, violation_kernel
from .elevator import faulty_elevator_kernel, norm_kernel
from .lateral import hold_kernel
from .thrust import throttle_kernel

__all__ = ["READS", "WRITES", "PLANT_TELEMETRY", "observed_kernel", "left_envelope_kernel",
           "telemetry_kernel", "command_kernel", "reader", "writer", "JSBSimView"]

#: the property read into each R_* slot, by PROPERTIES role, in slot order (the aero velocities give the
#: wind, JSBSimPlant.wind_body)
READS = ("U", "W", "Q", "theta", "Udot", "Qdot", "elevator_pos", "thrust", "phi", "P", "beta", "R", "altitude",
         "U_aero", "W_aero")
#: the command written from each O_* slot, by PROPERTIES role, in slot order
WRITES = ("elevator_cmd", "throttle_cmd", "aileron_cmd", "rudder_cmd")
# the plant's float state: the last elevator command before faults, the bank integral, the last lateral and
# throttle commands, the thrust scale of the faults the last observation was made under, the properties read
# after each FDM step (READS), and the four commands to write
(S_DE_PREV, S_INTEGRAL, S_AIL, S_RUD, S_THROTTLE, S_OBS_SCALE,
 R_U, R_W, R_Q, R_TH, R_UDOT, R_QDOT, R_DE, R_T, R_PHI, R_P, R_BETA, R_R, R_ALT, R_UA, R_WA,
 O_ELEV, O_THROTTLE, O_AIL, O_RUD, N_STATE) = range(26)
# the plant's constants: the pitch chain and the thrust map's grid, the lateral hold (LateralHold.gains), the
# fault state (written when failures fall due), the envelope; from C_MAP on the inverted thrust map, row by row
(C_PITCH_TRIM, C_RAD_MIN, C_RAD_MAX, C_THROTTLE_BIAS, C_MAP_T0, C_MAP_DT, C_MAP_U0, C_MAP_DU,
 C_AIL0, C_RUD0, C_PHI0, C_BETA0, C_K_PHI, C_K_I, C_K_P, C_K_BETA, C_K_R,
 C_THRUST_SCALE, C_STUCK, C_STUCK_AT, C_RATE_LIMIT, C_OFFSET,
 C_V_MIN, C_V_MAX, C_ALPHA_MAX, C_THETA_MAX, C_Q_MAX, C_MAP_NK, C_MAP_NJ, C_MAP) = range(30)
#: the plant's telemetry channels (JSBSimPlant.telemetry), in its order
PLANT_TELEMETRY = ("phi_deg", "beta_deg", "aileron_cmd", "rudder_cmd", "throttle", "altitude_ft")


@kernel
def observed_kernel(s):
    """The plant's observation from the properties read into ``s``: U, W, Q, theta, Udot, Qdot, the
    achieved elevator and thrust (net: times the failure's thrust scale), and the body wind (u, w)."""
    U, W = s[R_U], s[R_W]
    return (U, W, s[R_Q], s[R_TH], s[R_UDOT], s[R_QDOT], s[R_DE], s[R_T] * s[S_OBS_SCALE], U - s[R_UA],
            W - s[R_WA])


@kernel
def left_envelope_kernel(c, s):
    """Whether the state read into ``s`` has left the envelope of ``c`` (:func:`violation_kernel`)."""
    return violation_kernel((c[C_V_MIN], c[C_V_MAX], c[C_ALPHA_MAX], c[C_THETA_MAX], c[C_Q_MAX]),
                            s[R_U], s[R_W], s[R_Q], s[R_TH]) != 0


@kernel
def telemetry_kernel(s, out, k):
    """Column ``k`` of the plant's telemetry (:data:`PLANT_TELEMETRY`, a channel a row of ``out``)."""
    out[0, k], out[1, k] = math.degrees(s[R_PHI]), math.degrees(s[R_BETA])
    out[2, k], out[3, k], out[4, k], out[5, k] = s[S_AIL], s[S_RUD], s[S_THROTTLE], s[R_ALT]


@kernel
def command_kernel(c, s, cmd_de, cmd_T, dt):
    """The plant's side of a control step (JSBSimPlant.step): the elevator command (rad) through the
    elevator faults and the pitch chain, the thrust command (lbf) through the thrust map inverted at the
    current U, and the lateral hold; the four commands into ``s``'s O_* slots."""
    surface, s[S_DE_PREV] = faulty_elevator_kernel(cmd_de, s[S_DE_PREV], c[C_STUCK] != 0.0, c[C_STUCK_AT],
                                                   c[C_RATE_LIMIT], c[C_OFFSET], dt)
    s[O_ELEV] = norm_kernel(c[C_RAD_MIN], c[C_RAD_MAX], surface) - c[C_PITCH_TRIM]
    rows = c[C_MAP:C_MAP + int(c[C_MAP_NK]) * int(c[C_MAP_NJ])].reshape((int(c[C_MAP_NK]), int(c[C_MAP_NJ])))
    thr = throttle_kernel(rows, c[C_MAP_T0], c[C_MAP_DT], c[C_MAP_U0], c[C_MAP_DU], cmd_T,
                          s[R_U]) + c[C_THROTTLE_BIAS]
    s[S_THROTTLE] = s[O_THROTTLE] = 0.0 if thr < 0.0 else 1.0 if thr > 1.0 else thr
    ail, rud, s[S_INTEGRAL] = hold_kernel(c[C_AIL0], c[C_RUD0], c[C_PHI0], c[C_BETA0], c[C_K_PHI], c[C_K_I],
                                          c[C_K_P], c[C_K_BETA], c[C_K_R], s[S_INTEGRAL], s[R_PHI], s[R_P],
                                          s[R_BETA], s[R_R], dt)
    s[S_AIL] = s[O_AIL] = ail
    s[S_RUD] = s[O_RUD] = rud
    s[S_OBS_SCALE] = c[C_THRUST_SCALE]  # the faults the next observation is made under


def reader(getters: Sequence[Callable[[], float]]) -> Callable[["np.ndarray | memoryview[float]"], None]:
    """``read(s)``: the properties of :data:`READS` (their node getters, in order) into ``s``'s R_* slots (``s``
    the plant's float state, C-contiguous, or a memoryview of it)."""
    g0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11, g12, g13, g14 = getters
    # the slots are contiguous: one struct pack into the buffer, not 15 item stores (about 1.5 us of a step)
    pack_into, at = struct.Struct(f"={R_WA + 1 - R_U}d").pack_into, R_U * 8

    def read(s: "np.ndarray | memoryview[float]") -> None:  # unrolled: this is the per-step Python cost
        pack_into(s, at,  # type: ignore[arg-type]  # an array exports its buffer
                  g0(), g1(), g2(), g3(), g4(), g5(), g6(), g7(), g8(), g9(), g10(), g11(), g12(), g13(), g14())
    return read


def writer(setters: Sequence[Callable[[float], object]]) -> Callable[["np.ndarray | memoryview[float]"], None]:
    """``write(s)``: ``s``'s O_* slots to the elevator, throttle, aileron and rudder command nodes (``setters``,
    in that order)."""
    w0, w1, w2, w3 = setters

    def write(s: "np.ndarray | memoryview[float]") -> None:
        w0(s[O_ELEV])
        w1(s[O_THROTTLE])
        w2(s[O_AIL])
        w3(s[O_RUD])
    return write


@dataclass(frozen=True)
class JSBSimView:
    """A reset JSBSim plant as a compiled loop flies it (:meth:`JSBSimPlant.compiled_view`).

    ``constants`` (C_* layout) and ``state`` (the S_* slots as reset) are copied into the loop's arrays;
    the callables take the loop's views of them. ``read``/``write``: the property nodes (R_*, O_* slots);
    ``run``: one FDM step (False when JSBSim ends the simulation), ``substeps`` per control step;
    ``sim_time``: the FDM's clock, s; ``disturb(t)``: start the gusts and turbulence due at the start of the
    step at plant time ``t`` (None in still air); ``refresh_faults(constants)``: the plant's fault state
    into the C_* fault slots; ``finish(state, k)``: the plant's own record of what it holds after step ``k``;
    ``next_disturbance(t, k)``: the first step from ``k`` on at which ``disturb`` acts (``t`` the plant time
    at each step's start; ``len(t)`` for none); ``native``: the FDM's and its nodes' pointers for compiled
    code (:func:`.native.pointers`, READS then WRITES), or None where only the binding can be called.
    """

    constants: np.ndarray
    state: np.ndarray
    read: Callable[["np.ndarray | memoryview[float]"], None]
    write: Callable[["np.ndarray | memoryview[float]"], None]
    run: Callable[[], bool]
    substeps: range
    sim_time: Callable[[], float]
    disturb: Callable[[float], None] | None
    refresh_faults: Callable[[np.ndarray], None]
    finish: Callable[[np.ndarray, int], None]
    envelope: Envelope
    next_disturbance: Callable[[np.ndarray, int], int]
    native: np.ndarray | None = None
