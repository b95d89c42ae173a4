"""Atmosphere disturbances: steady wind, discrete 1-cosine gusts, Dryden turbulence (MIL-F-8785C).

Frames and signs: the steady wind is given in the earth frame (``headwind_fps``
against the flight direction, ``vertical_fps`` positive up); gusts and
turbulence are body-axis components (``u`` along x forward, ``w`` along z, positive
down like W). The plant's aerodynamics see the air-relative velocity
``(U - u_wind, W - w_wind)``.

Dryden turbulence (MIL-F-8785C sec. 3.7.2; MIL-HDBK-1797), one-sided PSDs in
temporal frequency omega (rad/s), airspeed V, so that the integral over
omega in [0, inf) is sigma^2:

.. math::

    \\Phi_u(\\omega) = \\sigma_u^2 \\frac{2 L_u}{\\pi V} \\frac{1}{1 + (L_u\\omega/V)^2}, \\qquad
    \\Phi_w(\\omega) = \\sigma_w^2 \\frac{L_w}{\\pi V} \\frac{1 + 3 (L_w\\omega/V)^2}{(1 + (L_w\\omega/V)^2)^2}

Scale lengths and intensities: below 1000 ft ``L_w = h``,
``L_u = h / (0.177 + 0.000823 h)^1.2``, ``sigma_w = 0.1 W20``,
``sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4`` with the wind at 20 ft ``W20`` =
15, 30, 45 kt for light, moderate, severe; above 2000 ft ``L_u = L_w = 1750 ft``
and ``sigma_u = sigma_w`` from the probability-of-exceedance curves (MIL-F-8785C
Fig. 7: light 1e-2, moderate 1e-3, severe 1e-5); linear in between.

Realisation, exact at the sample instants for a zero-order-held output: u is the
first-order Gauss-Markov process ``u[k+1] = a u[k] + sigma_u sqrt(1 - a^2) n[k]``,
``a = exp(-V dt / L_u)``; w is the state-space form of the Dryden w filter
``(1 + sqrt(3) tau s) / (1 + tau s)^2`` (``tau = L_w / V``), discretised with the
matrix exponential and the exact noise covariance (Van Loan), scaled to sigma_w.
"""
from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .constants import KT_TO_FPS
from .jit import kernel

__all__ = ["AtmosphereSpec", "BodyWind", "DrydenGenerator", "Gust", "JSBSIM_SEVERITY", "SteadyWind",
           "Turbulence", "W20_KT", "dryden_parameters", "dryden_psd", "dryden_step_kernel", "gust_kernel",
           "steady_wind_kernel"]

#: MIL-F-8785C low-altitude wind speed at 20 ft, kt, by intensity
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
#: JSBSim's severity index of the MIL-F-8785C Fig. 7 curve of each intensity (probability of exceedance
#: 1e-2 light, 1e-3 moderate, 1e-5 severe)
JSBSIM_SEVERITY = {"light": 3, "moderate": 4, "severe": 6}
# MIL-F-8785C Fig. 7, sigma (ft/s) against altitude (ft), the three curves used (as tabulated in JSBSim's FGWinds)
_FIG7_ALT_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0,
                80000.0)
_FIG7_SIGMA_FPS = {
    "light": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    "moderate": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    "severe": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
}


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)  # strict: "0.5" is not a number


class SteadyWind(_Model):
    """A steady wind: headwind (ft/s, against the flight direction) and vertical wind (ft/s, positive up)."""

    headwind_fps: float = Field(0.0, ge=-100, le=100, description="horizontal wind against the flight direction, ft/s")
    vertical_fps: float = Field(0.0, ge=-50, le=50, description="vertical wind, ft/s, positive up")


class Gust(_Model):
    """A discrete 1-cosine gust: ``v(t) = v_max/2 (1 - cos(2 pi (t - time_s) / (length_s)))`` for
    ``time_s <= t <= time_s + length_s``, in body axes."""

    time_s: Annotated[float, Field(ge=0, description="start, s")]
    length_s: Annotated[float, Field(gt=0, description="duration of the whole gust, s")]
    u_fps: float = Field(0.0, ge=-100, le=100, description="peak body-x gust velocity, ft/s")
    w_fps: float = Field(0.0, ge=-100, le=100, description="peak body-z gust velocity (positive down), ft/s")

    def at(self, t: float) -> tuple[float, float]:
        """The gust's (u, w), ft/s, at ``t`` (1-cosine over ``length_s`` from ``time_s``; zero outside)."""
        return gust_kernel(t, self.time_s, self.length_s, self.u_fps, self.w_fps)


@kernel
def gust_kernel(t, time_s, length_s, u_fps, w_fps):
    """The 1-cosine gust (:class:`Gust`) at ``t``: body (u, w), ft/s."""
    x = (t - time_s) / length_s
    if not 0.0 <= x <= 1.0:
        return 0.0, 0.0
    f = 0.5 * (1.0 - math.cos(2.0 * math.pi * x))
    return f * u_fps, f * w_fps


@kernel
def steady_wind_kernel(headwind_fps, vertical_fps, theta):
    """The steady earth wind (:class:`SteadyWind`) in body axes at pitch ``theta``: (u, w), ft/s."""
    xe, ze = -headwind_fps, -vertical_fps  # earth frame: -headwind forward, -vertical down
    c, sn = math.cos(theta), math.sin(theta)
    return c * xe - sn * ze, sn * xe + c * ze


@kernel
def dryden_step_kernel(u, x0, x1, a_u, b_u, Ad, Ld, C, n0, n1, n2):
    """One step of :class:`DrydenGenerator` from its state (u, x) with unit draws (n0, n1, n2): the
    current turbulence (u, w) = (u, C x), then the next state (u, x0, x1)."""
    w = C[0] * x0 + C[1] * x1
    return (u, w, a_u * u + b_u * n0, (Ad[0, 0] * x0 + Ad[0, 1] * x1) + (Ld[0, 0] * n1 + Ld[0, 1] * n2),
            (Ad[1, 0] * x0 + Ad[1, 1] * x1) + (Ld[1, 0] * n1 + Ld[1, 1] * n2))


class Turbulence(_Model):
    """Dryden turbulence: an intensity (MIL-F-8785C scale lengths and sigmas at the trim
    altitude), or the four explicit parameters."""

    model: Literal["dryden"] = "dryden"
    intensity: Literal["light", "moderate", "severe"] | None = None
    sigma_u_fps: Annotated[float, Field(ge=0, le=100)] | None = None
    sigma_w_fps: Annotated[float, Field(ge=0, le=100)] | None = None
    L_u_ft: Annotated[float, Field(gt=0, le=10000)] | None = None
    L_w_ft: Annotated[float, Field(gt=0, le=10000)] | None = None
    after_s: Annotated[float, Field(ge=0, description="onset, s")] = 0.0

    @model_validator(mode="after")
    def _one_form(self) -> "Turbulence":
        explicit = (self.sigma_u_fps, self.sigma_w_fps, self.L_u_ft, self.L_w_ft)
        if self.intensity is None and None in explicit:
            raise ValueError("give intensity (light, moderate, severe) or all of sigma_u_fps, sigma_w_fps, "
                             "L_u_ft, L_w_ft")
        if self.intensity is not None and any(v is not None for v in explicit):
            raise ValueError("give intensity or the explicit sigma_*/L_* parameters, not both")
        return self

    def parameters(self, altitude_ft: float) -> tuple[float, float, float, float]:
        """(sigma_u, sigma_w, L_u, L_w) in ft/s and ft at ``altitude_ft``."""
        if self.intensity is None:
            return self.sigma_u_fps, self.sigma_w_fps, self.L_u_ft, self.L_w_ft  # type: ignore[return-value]
        return dryden_parameters(self.intensity, altitude_ft)


def dryden_parameters(intensity: str, altitude_ft: float) -> tuple[float, float, float, float]:
    """MIL-F-8785C scale lengths and intensities (sigma_u, sigma_w, L_u, L_w), ft/s and ft."""
    h = max(altitude_ft, 10.0)
    high = float(np.interp(h, _FIG7_ALT_FT, _FIG7_SIGMA_FPS[intensity]))
    sw_low = 0.1 * W20_KT[intensity] * KT_TO_FPS
    if h <= 1000.0:
        k = 0.177 + 0.000823 * h
        return sw_low / k ** 0.4, sw_low, h / k ** 1.2, h
    if h <= 2000.0:
        f = (h - 1000.0) / 1000.0
        s = sw_low + f * (high - sw_low)
        L = 1000.0 + f * 750.0
        return s, s, L, L
    return high, high, 1750.0, 1750.0


def dryden_psd(omega: np.ndarray, sigma: float, L: float, V: float, component: str) -> np.ndarray:
    """The one-sided Dryden PSD of ``component`` ("u" or "w"), (ft/s)^2 per rad/s."""
    x = (L * np.asarray(omega) / V) ** 2
    if component == "u":
        return sigma ** 2 * 2.0 * L / (math.pi * V) / (1.0 + x)
    return sigma ** 2 * L / (math.pi * V) * (1.0 + 3.0 * x) / (1.0 + x) ** 2


class DrydenGenerator:
    """Samples of Dryden u and w turbulence at a fixed step ``dt_s`` (see the module docstring)."""

    def __init__(self, sigma_u: float, sigma_w: float, L_u: float, L_w: float, V: float, dt_s: float,
                 rng: np.random.Generator) -> None:
        from scipy.linalg import expm, solve_continuous_lyapunov

        self.rng = rng
        self.a_u = math.exp(-V * dt_s / L_u)
        self.b_u = sigma_u * math.sqrt(1.0 - self.a_u ** 2)
        tau = L_w / V
        A = np.array([[0.0, 1.0], [-1.0 / tau ** 2, -2.0 / tau]])
        B = np.array([[0.0], [1.0]])
        self.C = np.array([1.0 / tau ** 2, math.sqrt(3.0) / tau])
        P = solve_continuous_lyapunov(A, -B @ B.T)  # stationary covariance for unit noise intensity
        scale = sigma_w ** 2 / float(self.C @ P @ self.C) if sigma_w > 0 else 0.0
        # Van Loan: exact discrete transition and noise covariance over dt
        n = 2
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n], M[:n, n:], M[n:, n:] = -A, scale * (B @ B.T), A.T
        E = expm(M * dt_s)
        self.Ad = E[n:, n:].T
        Qd = self.Ad @ E[:n, n:]
        Qd = 0.5 * (Qd + Qd.T)
        self.Ld = np.linalg.cholesky(Qd + 1e-15 * np.eye(n)) if sigma_w > 0 else np.zeros((n, n))
        # start in the stationary distribution, so statistics hold from the first sample
        self.u = sigma_u * float(rng.standard_normal())
        self.x = np.linalg.cholesky(scale * P + 1e-15 * np.eye(n)) @ rng.standard_normal(n) if sigma_w > 0 \
            else np.zeros(n)

    def sample(self) -> tuple[float, float]:
        """The current (u, w), ft/s; then advance one step (three unit draws a step)."""
        n = self.rng.standard_normal(3)
        u, w, self.u, x0, x1 = dryden_step_kernel(self.u, self.x[0], self.x[1], self.a_u, self.b_u, self.Ad,
                                                  self.Ld, self.C, n[0], n[1], n[2])
        self.x = np.array([x0, x1])
        return u, w


class AtmosphereSpec(_Model):
    """Steady wind, discrete gusts and continuous turbulence; all optional."""

    wind: SteadyWind | None = None
    gusts: list[Gust] = []
    turbulence: Turbulence | None = None

    @property
    def active(self) -> bool:
        """Whether there is any wind, gust or turbulence."""
        return self.wind is not None or bool(self.gusts) or self.turbulence is not None


class BodyWind:
    """The harness-side atmosphere of one run: body-axis wind (u, w) at each control step.

    Used by plants that have no atmosphere of their own (the analytic plant); the steady
    wind is rotated into body axes with the pitch angle at the step.
    """

    def __init__(self, spec: AtmosphereSpec, airspeed_fps: float, altitude_ft: float, dt_s: float,
                 seed: np.random.SeedSequence) -> None:
        self.spec = spec
        self.turb: DrydenGenerator | None = None
        if spec.turbulence is not None:
            su, sw, Lu, Lw = spec.turbulence.parameters(altitude_ft)
            self.turb = DrydenGenerator(su, sw, Lu, Lw, airspeed_fps, dt_s, np.random.default_rng(seed))

    def at(self, t: float, theta: float) -> tuple[float, float]:
        """The body-axis wind (u, w), ft/s, at ``t`` for pitch angle ``theta``: steady wind, gusts and turbulence."""
        u = w = 0.0
        s = self.spec
        if s.wind is not None:
            su, sw = steady_wind_kernel(s.wind.headwind_fps, s.wind.vertical_fps, theta)
            u += su
            w += sw
        for g in s.gusts:
            gu, gw = g.at(t)
            u += gu
            w += gw
        if self.turb is not None:
            tu, tw = self.turb.sample()  # advances once per control step
            if t + 1e-9 >= s.turbulence.after_s:  # type: ignore[union-attr]
                u += tu
                w += tw
        return u, w
