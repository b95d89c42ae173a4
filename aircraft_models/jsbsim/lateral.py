"""Wings level, no sideslip: the lateral hold that keeps a JSBSim run longitudinal."""
from __future__ import annotations

from .settings import JSBSimSettings


class LateralHold:
    """Wings level, no sideslip: feedback about the trim's bank and sideslip, updated each control step.

    aileron = aileron_trim - k_phi e - k_phi_integral int(e) - k_p p,  e = phi - phi_trim;
    rudder  = rudder_trim  - k_beta (beta - beta_trim) + k_r r.
    (c172p signs: positive aileron rolls right, positive rudder yaws left.)
    """

    __slots__ = ("ail0", "rud0", "phi0", "beta0", "k_phi", "k_i", "k_p", "k_beta", "k_r", "integral",
                 "aileron", "rudder")

    def __init__(self, aileron_trim: float, rudder_trim: float, phi_trim: float, beta_trim: float,
                 s: JSBSimSettings) -> None:
        self.ail0, self.rud0, self.phi0, self.beta0 = aileron_trim, rudder_trim, phi_trim, beta_trim
        self.k_phi, self.k_i, self.k_p, self.k_beta, self.k_r = s.k_phi, s.k_phi_integral, s.k_p, s.k_beta, s.k_r
        self.integral = 0.0
        self.aileron, self.rudder = aileron_trim, rudder_trim

    def command(self, phi: float, p: float, beta: float, r: float, dt: float) -> tuple[float, float]:
        e = phi - self.phi0
        self.integral += e * dt
        a = self.ail0 - self.k_phi * e - self.k_i * self.integral - self.k_p * p
        d = self.rud0 - self.k_beta * (beta - self.beta0) + self.k_r * r
        self.aileron = -1.0 if a < -1.0 else 1.0 if a > 1.0 else a
        self.rudder = -1.0 if d < -1.0 else 1.0 if d > 1.0 else d
        return self.aileron, self.rudder


