"""Wings level, no sideslip: the lateral hold that keeps a JSBSim run longitudinal."""
from __future__ import annotations

from ..jit import kernel
from .settings import JSBSimSettings

__all__ = ["LateralHold", "hold_kernel"]


@kernel
def hold_kernel(ail0, rud0, phi0, beta0, k_phi, k_i, k_p, k_beta, k_r, integral, phi, p, beta, r, dt):
    """One control step of :class:`LateralHold`: (aileron, rudder, the bank error's new integral)."""
    e = phi - phi0
    integral += e * dt
    a = ail0 - k_phi * e - k_i * integral - k_p * p
    d = rud0 - k_beta * (beta - beta0) + k_r * r
    return -1.0 if a < -1.0 else 1.0 if a > 1.0 else a, -1.0 if d < -1.0 else 1.0 if d > 1.0 else d, integral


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

    def gains(self) -> tuple[float, ...]:
        """The constants of :func:`hold_kernel`, in its order."""
        return (self.ail0, self.rud0, self.phi0, self.beta0, self.k_phi, self.k_i, self.k_p, self.k_beta, self.k_r)

    def command(self, phi: float, p: float, beta: float, r: float, dt: float) -> tuple[float, float]:
        """The aileron and rudder commands of this step, holding wings level and zero sideslip."""
        self.aileron, self.rudder, self.integral = hold_kernel(*self.gains(), self.integral, phi, p, beta, r, dt)
        return self.aileron, self.rudder


