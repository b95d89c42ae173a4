"""Stability margins of one loop broken at one point, by python-control.

``L`` is the loop transfer function of a negative-feedback loop broken at one point (``L = K P``: the
signal injected at the break, round the loop, back to the break with the sign such that the loop closes
as ``1 + L``). The classical margins are :func:`control.stability_margins`'s (the smallest gain margin
and the phase margin at the gain crossover that gives the smallest one); the delay margin is the phase
margin over the gain crossover frequency,

.. math::

    \\tau_{dm} = \\frac{\\phi_m \\, (\\mathrm{rad})}{\\omega_{gc}},

the pure time delay that would use up the phase margin. The disk margins (skew 0, the balanced
sensitivity :math:`(S - T)/2`) are :func:`control.disk_margins`' over :data:`OMEGA`; python-control
0.10.2 computes them for a StateSpace or TransferFunction only, so a measured
:class:`control.FrequencyResponseData` gets the classical margins and no disk margins (None).

A gain margin that does not exist (the phase never crosses -180 deg) is ``inf`` (None in JSON); so is
a phase margin whose loop never crosses 0 dB.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import control
import numpy as np

__all__ = ["LoopMargins", "OMEGA", "loop_margins"]

#: frequencies of the disk margins, rad/s (1e-3 to 1e3, 20 points a decade: a light aeroplane's phugoid to
#: well beyond its actuators)
OMEGA = np.logspace(-3.0, 3.0, 121)


@dataclass(frozen=True)
class LoopMargins:
    """The margins of one loop at one break point.

    Attributes
    ----------
    gain_margin_db : factor by which the loop gain may rise before instability, dB (inf: none)
    phase_margin_deg : phase lag that may be added at the gain crossover, deg (inf: no crossover)
    gain_crossover_rad_s : where |L| = 1, rad/s (nan: none)
    phase_crossover_rad_s : where the phase is -180 deg, rad/s (nan: none)
    delay_margin_s : the phase margin over the gain crossover, s
    disk_margin_alpha : the balanced disk margin alpha (skew 0), nan for frequency-response data
    disk_gain_margin_db, disk_phase_margin_deg : the gain and phase variations that disk admits at once
    """

    gain_margin_db: float
    phase_margin_deg: float
    gain_crossover_rad_s: float
    phase_crossover_rad_s: float
    delay_margin_s: float
    disk_margin_alpha: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float

    def as_dict(self) -> dict[str, float | None]:
        """The margins by name, a non-finite one as None (strict JSON)."""
        return {k: (float(v) if math.isfinite(v) else None) for k, v in asdict(self).items()}


def _db(gm: float) -> float:
    if not math.isfinite(gm) or gm <= 0.0:
        return math.inf if not math.isfinite(gm) or gm == 0.0 else math.nan
    return 20.0 * math.log10(gm)


def loop_margins(L, omega: np.ndarray | None = None) -> LoopMargins:
    """The margins of the SISO loop transfer function ``L`` (module docstring).

    Parameters
    ----------
    L : control.StateSpace, control.TransferFunction or control.FrequencyResponseData
        The broken-loop transfer, negative feedback (the loop closes as 1 + L).
    omega : array, optional
        Frequencies of the disk margins, rad/s (default :data:`OMEGA`).

    Returns
    -------
    LoopMargins
    """
    if not (isinstance(L, control.LTI) and L.ninputs == 1 and L.noutputs == 1):
        raise TypeError(f"need a SISO python-control system or frequency response, got {type(L).__name__}")
    gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(L)
    gm, pm, wpc, wgc = (float(v) for v in (gm, pm, wpc, wgc))
    if not math.isfinite(pm):  # no gain crossover: |L| below (or above) 1 everywhere
        pm, wgc = math.inf, math.nan
    delay = math.radians(pm) / wgc if math.isfinite(pm) and wgc > 0 else math.inf
    if isinstance(L, control.FrequencyResponseData):
        alpha = dgm = dpm = math.nan
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            alpha, dgm, dpm = (float(v) for v in control.disk_margins(L, OMEGA if omega is None else omega))
    return LoopMargins(_db(gm), pm, wgc, wpc if math.isfinite(gm) else math.nan, delay, alpha, dgm, dpm)
